#pragma once
// Soilbox's public header: what a program built on the library uses. Load a scene and a replay,
// build a Simulation and step it (or run it with outputs through runScene), set the operator's
// inputs from code (Simulation::setInput), read its state through the soil module's front
// (soil/SoilWorld.h), the dozer's (vehicle/Dozer.h) and the metrics row (metricNames and
// metricValues), and save or restore it. Installed with the package (find_package(Soilbox)). Everything else in src/ is the application's own.
#include "src/Checkpoint.h"
#include "src/InputError.h"
#include "src/Outputs.h"
#include "src/Replay.h"
#include "src/Runner.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"
