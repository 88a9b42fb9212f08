// dem-run: the DEM engine.  Starts from a snapshot file (any frame of another run, or a
// hand-made file) or a scenario, and appends frames to a snapshot stream; --resume continues
// an interrupted or finished run bit for bit.  See docs/dem-run.md.
#include "atomic_output.hpp"
#include "cli.hpp"
#include "errors.hpp"
#include "run_loop.hpp"
#include "scenario.hpp"
#include "snapshot_io.hpp"
#include "xdmf.hpp"

#include <sys/resource.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>
#include <numeric>

using namespace gs;

namespace {

std::atomic<bool> g_stop{false};
extern "C" void on_signal(int) { g_stop.store(true); }

/// Adds the flow height to each frame and keeps the kinetic energies for the steady marker.
struct Bookkeeping {
  const StaticData* st = nullptr;
  std::vector<double> times, kinetic;
  void note(Frame& f) {
    f.diag.flow_height = flow_height(*st, f);
    times.push_back(f.time);
    kinetic.push_back(f.diag.kinetic);
  }
  double steady() const { return steady_time(times, kinetic); }
};

/// Frames to a file (SnapshotWriter) or a pipe (FrameSink), with the flow height added.
template <class Out>
struct StreamOutput : FrameOutput {
  Out* out;
  Bookkeeping* book;
  StreamOutput(Out* o, Bookkeeping* b) : out(o), book(b) {}
  void frame(const Frame& f) override {
    Frame g = f;
    book->note(g);
    out->write_frame(g);
  }
  void series(const SpringSeries& s) override { if (s.samples()) out->write_series(s); }
};

}  // namespace

int main(int argc, char** argv) {
  Tool tool("dem-run", "DEM simulation of spheres: appends frames to a snapshot stream (docs/dem-run.md)");
  CLI::App& app = tool.app();
  std::string input, resume, scenario;
  long frame_index = -1;
  double t_end = NAN, frame_interval = 0.5;
  int64_t sample_interval = 100;
  int threads = 1;
  int tile_steps = EngineParams{}.tile_steps;
  std::string verlet = "consistent";
  double skin = 0.1;
  int deflate = 0;
  bool init_only = false, timing = false;
  Overrides ov;

  tool.add_output("output snapshot stream (HDF5; '-' streams to stdout); written as OUT.partial until finished", false);
  app.add_option("--input", input, "start from a frame of this snapshot stream");
  app.add_option("--frame", frame_index, "frame of --input to start from (default: last; negative counts from the end)");
  app.add_option("--resume", resume, "continue RUN.h5 (or RUN.h5.partial) from its last regular frame");
  app.add_option("--scenario", scenario, "build the initial state from a scenario: " + scenario_names());
  app.add_option("--t-end", t_end, "end time (absolute)")->required(false);
  app.add_option("--frame-interval", frame_interval, "time between frames")->check(CLI::PositiveNumber);
  app.add_option("--sample-interval", sample_interval, "steps per spring-series sample (0: none)")->check(CLI::NonNegativeNumber);
  app.add_option("--threads", threads, "OpenMP threads (results are bitwise reproducible for a fixed count)")->check(CLI::PositiveNumber);
  app.add_option("--tile-steps", tile_steps,
                 "steps advanced per time tile, slab by slab while the data is in cache (1: untiled; part of the run's results)")
      ->check(CLI::PositiveNumber);
  app.add_option("--verlet", verlet, "consistent (dashpots see full-step velocities) or standard")
      ->check(CLI::IsMember({"consistent", "standard"}));
  app.add_option("--skin", skin, "neighbour-list skin")->check(CLI::NonNegativeNumber);
  app.add_option("--deflate", deflate, "gzip level 0-9 for frame datasets")->check(CLI::Range(0, 9));
  app.add_flag("--init-only", init_only, "write the start state as a one-frame stream and stop (conversion, forks)");
  app.add_flag("--timing", timing, "print loop time, throughput, contacts per particle and peak memory on stderr");
  add_override_options(app, ov);
  ScenarioOptions sc;
  add_scenario_options(app, sc);

  return tool.run(argc, argv, [&]() -> int {
    const int sources = !input.empty() + !resume.empty() + !scenario.empty();
    if (sources != 1) throw UsageError("give exactly one of --input, --resume, --scenario");
    std::signal(SIGINT, on_signal);
    std::signal(SIGTERM, on_signal);

    StaticData st;
    Frame start;
    EngineParams ep;
    int64_t frame_steps = 0, end_step = 0;
    std::string out_path = tool.output();
    std::unique_ptr<SnapshotWriter> writer;
    std::unique_ptr<OutputFile> out_file;
    std::unique_ptr<FrameSink> sink;
    Bookkeeping book;

    if (!resume.empty()) {
      // The run's own choices are in its markers; only the end time may change.  Naming the
      // partial file itself (RUN.h5.partial, the file an interrupted run leaves) means its run.
      const std::string suffix = OutputFile::partial_name("");
      if (resume.size() > suffix.size() && resume.compare(resume.size() - suffix.size(), suffix.size(), suffix) == 0)
        resume.erase(resume.size() - suffix.size());
      std::string path = resume;
      const std::string partial = OutputFile::partial_name(resume);
      const bool finished = !file_exists(partial);
      if (finished && !file_exists(resume)) throw InputError(resume + ": no such run (nor " + partial + ")");
      if (!finished) path = partial;
      long keep = 0;
      size_t n_stored = 0;
      {  // read what is needed, and close the file before it is reopened for appending
      SnapshotFile f = SnapshotFile::open(path);
      st = f.static_data();
      frame_steps = static_cast<int64_t>(f.marker("frame_steps"));
      if (!(frame_steps > 0)) throw InputError(path + ": not a dem-run stream (no frame_steps marker)");
      ep.sample_interval = static_cast<int64_t>(f.marker("sample_steps"));
      ep.neighbor.skin = f.marker("skin");
      ep.variant = f.marker("verlet_standard") == 1 ? VerletVariant::standard : VerletVariant::consistent;
      ep.threads = app.count("--threads") ? threads : static_cast<int>(f.marker("threads"));
      // Streams from before the tiles were stepped one step at a time.
      const double tiles = f.marker("tile_steps");
      ep.tile_steps = app.count("--tile-steps") ? tile_steps : std::isnan(tiles) ? 1 : static_cast<int>(tiles);
      end_step = static_cast<int64_t>(f.marker("end_step"));
      // Resume from the last regular frame: an interrupt frame is off the frame grid.
      const std::vector<int64_t> steps = f.steps();
      keep = static_cast<long>(steps.size());
      n_stored = steps.size();
      while (keep > 0 && !is_regular_frame(steps[keep - 1], frame_steps)) --keep;
      if (keep == 0) throw InputError(path + ": no complete regular frame to resume from");
      start = f.read_frame(static_cast<size_t>(keep - 1));
      for (long k = 0; k < keep; ++k) {
        const Frame prior = f.read_frame(static_cast<size_t>(k), false);
        book.times.push_back(prior.time);
        book.kinetic.push_back(prior.diag.kinetic);
      }
      }
      if (!std::isnan(t_end)) end_step = start.step + static_cast<int64_t>(std::llround((t_end - start.time) / st.setup.dt));
      if (end_step <= start.step && static_cast<size_t>(keep) == n_stored) {
        std::fprintf(stderr, "dem-run: %s is already at t = %g; nothing to do\n", resume.c_str(), start.time);
        return kExitOk;
      }
      if (finished && std::rename(resume.c_str(), partial.c_str()) != 0) throw IoError(resume + ": cannot reopen for appending");
      out_path = resume;
      out_file = std::make_unique<OutputFile>(resume, true);
      writer = std::make_unique<SnapshotWriter>(SnapshotWriter::append(partial, static_cast<size_t>(keep)));
      writer->set_marker("end_step", static_cast<double>(end_step));
      writer->set_marker("threads", ep.threads);
      writer->set_marker("tile_steps", ep.tile_steps);
    } else {
      if (out_path.empty()) throw UsageError("--output is required");
      if (std::isnan(t_end) && !init_only) throw UsageError("--t-end is required");
      if (!input.empty()) {
        SnapshotFile f = SnapshotFile::open(input);
        st = f.static_data();
        const long nf = static_cast<long>(f.n_frames());
        if (nf == 0) throw InputError(input + ": has no frames");
        const long k = frame_index < 0 ? nf + frame_index : frame_index;
        if (k < 0 || k >= nf) throw UsageError("--frame " + std::to_string(frame_index) + ": " + input + " has " + std::to_string(nf) + " frames");
        start = f.read_frame(static_cast<size_t>(k));
        // A new run computes its own forces (its parameters may differ); it keeps the springs.
        start.force.clear();
        start.torque.clear();
      } else {
        build_scenario(scenario, sc, st, start);
      }
      apply_overrides(app, ov, st, start);
      ep.threads = threads;
      ep.tile_steps = tile_steps;
      ep.sample_interval = sample_interval;
      ep.neighbor.skin = skin;
      ep.variant = verlet == "standard" ? VerletVariant::standard : VerletVariant::consistent;
      frame_steps = std::llround(frame_interval / st.setup.dt);
      if (frame_steps < 1) throw UsageError("--frame-interval is shorter than one time step");
      // By default the sample interval shrinks to fit the frame grid.
      if (!app.count("--sample-interval") && sample_interval > 0) sample_interval = std::gcd(frame_steps, sample_interval);
      ep.sample_interval = sample_interval;
      if (sample_interval > 0 && frame_steps % sample_interval != 0)
        throw UsageError("--frame-interval (" + std::to_string(frame_steps) + " steps) must be a multiple of --sample-interval (" +
                         std::to_string(sample_interval) + " steps)");
      end_step = init_only ? start.step : start.step + std::llround((t_end - start.time) / st.setup.dt);
      if (end_step <= start.step && !init_only) throw UsageError("--t-end must be after the start time " + std::to_string(start.time));
      st.config = tool.resolved_options();
    }

    Engine engine(st, start, ep);
    book.st = &st;

    const Provenance prov = resume.empty() ? tool.provenance_of_files(input.empty() ? std::vector<std::string>{} : std::vector<std::string>{input})
                                           : Provenance{};
    std::unique_ptr<FrameOutput> out;
    if (writer) {
      out = std::make_unique<StreamOutput<SnapshotWriter>>(writer.get(), &book);
    } else if (out_path == "-") {
      sink = FrameSink::create("-", st, prov);
      out = std::make_unique<StreamOutput<FrameSink>>(sink.get(), &book);
      out->frame(engine.frame());
    } else {
      out_file = std::make_unique<OutputFile>(out_path, true);
      writer = std::make_unique<SnapshotWriter>(SnapshotWriter::create(out_file->path(), st, prov, deflate));
      writer->set_marker("frame_steps", static_cast<double>(frame_steps));
      writer->set_marker("sample_steps", static_cast<double>(ep.sample_interval));
      writer->set_marker("skin", ep.neighbor.skin);
      writer->set_marker("verlet_standard", ep.variant == VerletVariant::standard ? 1 : 0);
      writer->set_marker("threads", ep.threads);
      writer->set_marker("tile_steps", ep.tile_steps);
      writer->set_marker("end_step", static_cast<double>(end_step));
      out = std::make_unique<StreamOutput<SnapshotWriter>>(writer.get(), &book);
      out->frame(engine.frame());
    }

    RunControl rc;
    rc.end_step = end_step;
    rc.frame_steps = frame_steps;
    const int64_t first = engine.step();
    rc.progress = [&](const Engine& e) {
      char line[160];
      std::snprintf(line, sizeof line, "t = %.4f (%.1f %%)", e.time(), 100.0 * (e.step() - first) / std::max<int64_t>(1, end_step - first));
      tool.progress(line);
    };
    const auto t0 = std::chrono::steady_clock::now();
    const RunResult r = init_only ? RunResult::finished : run_until(engine, rc, *out, g_stop);
    const double loop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    tool.progress_done();
    if (timing) {
      size_t moving = 0;
      for (uint8_t fx : st.particles.fixed) moving += fx ? 0 : 1;
      struct rusage ru;
      getrusage(RUSAGE_SELF, &ru);
      const double steps = static_cast<double>(engine.step() - first);
      std::fprintf(stderr, "dem-run: timing threads=%d steps=%.0f moving=%zu loop_s=%.4f particle_steps_per_s=%.6g contacts_per_particle=%.4f peak_rss_mb=%.1f "
                   "tile_steps=%d tiles=%zu slabs=%zu sweep=%s split=%zu range=%zu-%zu boundary_wait_s=%.3f,%.3f filled=%zu,%zu list_builds=%zu list_shear=%.3g late_rebuilds=%zu\n",
                   ep.threads, steps, moving, loop_s, steps * static_cast<double>(moving) / loop_s, engine.contacts_per_particle(),
                   static_cast<double>(ru.ru_maxrss) / 1024.0, ep.tile_steps, engine.tiles_run(),
                   engine.slabs().empty() ? size_t{0} : engine.slabs().size() - 1,
                   engine.sweeps_folded_x() ? "x-folded" : "z", engine.tile_split(), engine.split_range().first,
                   engine.split_range().second, engine.boundary_wait(0), engine.boundary_wait(1),
                   engine.filled_positions(0), engine.filled_positions(1),
                   engine.neighbors().builds(), norm(engine.list_shear()), engine.late_rebuilds());
    }
    if (engine.late_rebuilds() > 0)
      std::fprintf(stderr,
                   "dem-run: warning: %zu time tiles found a particle beyond the skin test's limit (their look-ahead fell short; "
                   "the list was rebuilt after each); --tile-steps 1 or a larger --skin rules out missed contacts\n",
                   engine.late_rebuilds());
    // The steady-state marker: see steady_time() (scenario.hpp) for the rule.
    const double t_steady = book.steady();
    if (sink) {
      sink->set_marker("steady_time", t_steady);
      sink->finish();
    }
    if (writer) {
      writer->set_marker("steady_time", t_steady);
      writer->close();
    }
    if (r == RunResult::interrupted) {
      std::fprintf(stderr, "dem-run: interrupted at t = %g; final frame written to %s; continue with --resume %s\n", engine.time(),
                   out_file ? out_file->path().c_str() : "stdout", out_path.c_str());
      return kExitInterrupted;
    }
    if (out_file) {
      out_file->commit();
      write_snapshot_xdmf(out_path);
    }
    return kExitOk;
  });
}
