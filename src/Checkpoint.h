#pragma once
// Checkpoints: the whole simulation state in a file, so that a run can stop and go on later, bit
// for bit as if it had not stopped (`soilbox run --checkpoint-at T FILE`, `--resume FILE`).
//
// The file is a header ("SOILBOX CHECKPOINT", a format version, the build's version), the state's
// length, the state (Simulation::save) and its FNV-1a digest. It is for the same build, scene,
// replay and options that wrote it: the scene's sizes are checked on resume, its parameters are
// not (docs/cli.md).
#include <string>

namespace soilbox {

class Simulation;

/// The checkpoint file's bytes for sim's state.
std::string checkpointBytes(const Simulation& sim);

/// Reads a checkpoint into sim, which was built from the scene and replay that wrote it. Throws
/// InputError (naming the file) for a file that is not a whole checkpoint or not of this scene.
void readCheckpoint(const std::string& path, Simulation& sim);

}  // namespace soilbox
