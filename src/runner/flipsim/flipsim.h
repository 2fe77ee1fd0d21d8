/// @file flipsim/flipsim.h
/// The one header a program needs to drive flipsim (an installed package: find_package(flipsim)
/// and link flipsim::flipsim; examples/minimal/ builds against it):
///   - flipsim::load_scene / scene_from_json / scene_to_json (flipsim/run.h),
///   - flipsim::Simulation: advance_frame(), time(), frame(), particles(), request_stop()
///     (flipsim/sim/simulation.h),
///   - flipsim::run(scene, RunOptions): the whole run as `flipsim run` does it (flipsim/run.h),
///   - flipsim::InputError for bad input (flipsim/core/error.h).
#pragma once

#include "flipsim/core/error.h"
#include "flipsim/run.h"
#include "flipsim/sim/scene.h"
#include "flipsim/sim/simulation.h"
