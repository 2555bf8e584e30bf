#pragma once
// The strategy parts a ScanSession is built with, chosen from the config:
// how a level is walked (the planner's ContourFollower or RadialSweep) and how
// its hits become contours (level assembly, then stylus compensation).

#include "daemon/config.hpp"
#include "daemon/level_assembly.hpp"
#include "daemon/scan_session.hpp"

namespace lamina::daemon {

WalkerFactory make_walker_factory(const Config& config);
/// How level assembly is tuned by [scan] (point spacing, gaps, outliers).
AssemblyOptions assembly_options(const Config& config);
LevelAssembler make_level_assembler(const Config& config);

}  // namespace lamina::daemon
