#pragma once
// The strategy parts a ScanSession is built with, chosen from the config:
// how a level is walked (LevelWalk, or the planner's RadialSweep) and how
// its hits become contours (level assembly, then stylus compensation).

#include "daemon/config.hpp"
#include "daemon/journal.hpp"
#include "daemon/level_assembly.hpp"
#include "daemon/level_walk.hpp"
#include "daemon/search_map.hpp"
#include "daemon/scan_session.hpp"

namespace lamina::daemon {

WalkerFactory make_walker_factory(const Config& config);
/// A finished level's hits (ball centres, in probing order) as the next
/// level's walk sees them: its contours with their forest parity, and
/// where its walk ended.
LevelPrediction level_prediction(const std::vector<journal::Hit>& hits, double z, const Config& config);
/// The scan's search map, its free-column lattice fine enough for holes
/// scan.min_feature across to hold a lattice point the stylus ball fits at.
SearchMap make_search_map(const Config& config);
/// How level assembly is tuned by [scan] (point spacing, gaps, outliers).
AssemblyOptions assembly_options(const Config& config);
LevelAssembler make_level_assembler(const Config& config);

}  // namespace lamina::daemon
