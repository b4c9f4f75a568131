#pragma once

#include <string>
#include <vector>

#include "alper/core/dataset.h"
#include "alper/testing/stereo/synthetic.h"

namespace alper::testing {

// A dataset whose frames are ray-cast views of a SyntheticTerrain (exact
// depth, exact rectification), for tests that need no Blender. Frame i has
// the pose poses[i] (roll/pitch/yaw and position; z is put on the ground).
struct SyntheticDatasetSpec {
  stereo::SyntheticTerrain terrain;
  CameraModel camera = stereo::SyntheticCamera(320, 256);
  std::vector<Pose3> world_from_rover;
};

// world_from_rover with its z on the terrain at (x, y).
Pose3 OnGround(const stereo::SyntheticTerrain& terrain, double x, double y, double roll_deg,
               double pitch_deg, double yaw_deg);

DatasetContent SyntheticDatasetContent(const SyntheticDatasetSpec& spec);

}  // namespace alper::testing
