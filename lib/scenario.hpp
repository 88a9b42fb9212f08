#pragma once
/// @file scenario.hpp
/// Initial states for dem-run: the paper's chute (rough base, bulk, intruders on springs),
/// intruder insertion into an existing state (fork), a LAMMPS data file import (benchmark),
/// and the command-line overrides of contact and run parameters.  docs/dem-run.md.
#include "snapshot.hpp"

#include <CLI/CLI.hpp>

#include <string>
#include <vector>

namespace gs {

/// Species indices of the chute scenario.
enum ChuteSpecies : int32_t { kBulk = 0, kBase = 1, kIntruder = 2 };

/// One intruder: diameter (size ratio S with d_b = 1), spring anchor height, stiffness
/// (inf holds the height), written on the command line as "S,z_I,k".
struct IntruderSpec {
  double S = 2.4;
  double z_anchor = 15;
  double k = 20;
};
/// Parses "S,z_I,k" (k may be "inf"); throws UsageError naming the text.
IntruderSpec parse_intruder(const std::string& text);

struct ScenarioOptions {
  double lx = 30, ly = 8.9, lz = 40;   ///< box; x, y periodic, z bounded below by the base
  double d_bulk = 1;
  double height = 32;                  ///< target flow height (sets the number of bulk particles) ...
  long n_bulk = 0;                     ///< ... unless this is > 0
  double nu_fill = 0.577;              ///< solid fraction assumed to turn a height into a count
  double d_base = 0.85;
  double lattice_gap = 0.02;           ///< extra spacing of the initial bulk lattice (relative to d)
  double v_random = 0.1;               ///< rms of the initial random velocities
  unsigned long seed = 1;
  std::vector<std::string> intruders;  ///< "S,z_I,k" each
  std::string lammps_data;             ///< scenario "lammps": the data file to read
};

/// Contact and run parameters given on the command line; they apply to any start (a scenario
/// is built with the paper's values, then these replace what was given).  A new t_c without
/// a new dt sets dt = t_c / 50.
struct Overrides {
  double dt = 1e-4, tc = 0.005, rc = 0.1, mu = 0.5, mu_bi = 0.5, kt_over_kn = 2.0 / 7.0, gt_over_gn = 1.0;
  double theta_deg = 22, g = 1;
  std::vector<std::string> mu_pair;    ///< "a,b,mu"
  std::vector<std::string> insert;     ///< intruders to insert: "S,z_I,k"
  int replicate_x = 1;                 ///< copies of the state side by side along x
};

/// Copies the state n times along x (the box grows n-fold); contacts are copied too.
void replicate_x(int n, StaticData& st, Frame& f);

void add_scenario_options(CLI::App& app, ScenarioOptions& o);
void add_override_options(CLI::App& app, Overrides& o);
/// Applies the overrides given on the command line (app.count > 0) to a start state.
void apply_overrides(const CLI::App& app, const Overrides& o, StaticData& st, Frame& f);

/// The scenario names, for --help.
std::string scenario_names();
/// Builds the initial state of a named scenario; throws UsageError for an unknown name.
void build_scenario(const std::string& name, const ScenarioOptions& o, StaticData& st, Frame& f);

/// The chute: a saturated random monolayer of fixed base spheres (random sequential addition
/// in the slab 0 <= z <= d_base/2), the bulk spheres above it (a loose simple-cubic lattice, or
/// a random overlap-free fill when the lattice does not fit below lz) with
/// small random velocities, and the intruders at (x, L_y/2, z_I), spread along x, with every
/// bulk sphere they overlap removed.
void build_chute(const ScenarioOptions& o, StaticData& st, Frame& f);

/// Inserts intruders into a state (fork): species kIntruder is added if absent (with the
/// bulk's parameters); overlapping free particles are removed; positions spread along x.
void insert_intruders(const std::vector<IntruderSpec>& specs, double mu_bi, StaticData& st, Frame& f);

/// Reads a LAMMPS data file (atom_style sphere, with Velocities) as the paper's units.
void read_lammps_data(const std::string& path, const ScenarioOptions& o, StaticData& st, Frame& f);

/// Lowest height a bulk sphere of radius r can reach over the base at the worst (x, y) of a
/// grid of spacing h: -inf if it can fall through.  Used to check the base is dense enough.
double base_support_height(const StaticData& st, const Frame& f, double r, double h);

/// Flow height: where the solid fraction profile (exact sphere slices, bins of 0.1) falls to
/// half its bulk (median) value, measured from z = 0, scanning down from the top.
double flow_height(const StaticData& st, const Frame& f);

/// Steady-state time: with E the mean kinetic energy over the last half of the frames, the
/// earliest frame time after which every frame's kinetic energy stays within +-band*E.
/// NaN if fewer than 4 frames or the last frame is already outside.
double steady_time(const std::vector<double>& times, const std::vector<double>& kinetic, double band = 0.1);

bool file_exists(const std::string& path);

}  // namespace gs
