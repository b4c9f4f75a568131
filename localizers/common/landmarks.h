#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace alper::loc {

// A landmark of the orbital network: a point picked in the orbital
// orthoimage, by an operator (simulated or not) or by a detector, in the world
// frame W. The ground segment writes them; the board segment reads them.
struct OrbitalLandmark {
  long long id = 0;
  Eigen::Vector2d point_in_world = Eigen::Vector2d::Zero();  // m
  double sigma_m = 0.25;  // 1-sigma position uncertainty per axis (m)
};

// The landmark file: CSV with columns id, x, y, sigma_m (m, world frame).
// Readers throw alper::Error naming the file and line; ids must be unique,
// positions finite, sigma_m > 0.
std::vector<OrbitalLandmark> ReadLandmarks(const std::string& path);
// Written atomically (a reader sees the old file or the new one).
void WriteLandmarks(const std::string& path, const std::vector<OrbitalLandmark>& landmarks);

}  // namespace alper::loc
