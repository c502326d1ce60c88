#pragma once
// Soilbox's public header: what a program built on the library uses. Load a scene and a replay,
// build a Simulation and step it (or run it with outputs through runScene), read its state
// through the soil module's front (soil/SoilWorld.h) and the dozer's (vehicle/Dozer.h), and save
// or restore it. Everything else in src/ is the application's own.
#include "src/Checkpoint.h"
#include "src/InputError.h"
#include "src/Replay.h"
#include "src/Runner.h"
#include "src/SceneLoader.h"
#include "src/Simulation.h"
