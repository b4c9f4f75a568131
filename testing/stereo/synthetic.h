#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

#include "alper/core/dataset.h"
#include "alper/core/pose.h"

namespace alper::stereo {

// A procedural terrain with an analytic height and albedo, ray-cast into an
// exact rectified stereo pair with its true depth: the test and benchmark
// input that needs no Blender. Heights: a gentle undulation plus dome-shaped
// rocks on a jittered 2 m lattice; albedo: multi-octave value noise (2 m to
// 4 cm), uniformly lit (no shading, so both eyes see the same radiance).
struct SyntheticTerrain {
  uint64_t seed = 1;
  double undulation_m = 0.15;   // m, amplitude of the smooth relief
  double rock_fraction = 0.35;  // lattice cells (2 m × 2 m) holding a rock
  double rock_min_diameter_m = 0.3, rock_max_diameter_m = 0.9;  // m
  double rock_height_ratio = 0.4;  // rock height / diameter

  double Height(double x, double y) const;  // m, world z of the surface
  double Albedo(double x, double y) const;  // grey level, about 30..225
};

struct SyntheticPair {
  cv::Mat1b left, right;
  cv::Mat1f depth;  // planar depth (left camera z), m; NaN for the sky
};

// Ray-casts both eyes of a rectified pair: the right camera is the left one
// moved by +baseline_m along its x axis. Rays that do not hit the terrain
// within max_range_m see a uniform sky (grey 200).
SyntheticPair RenderSyntheticPair(const SyntheticTerrain& terrain, const CameraModel& camera,
                                  const Pose3& world_from_camera, double max_range_m = 60.0);

// A 640×512, 60° HFOV, 0.2 m baseline camera on a 1.5 m mast tilted down 25°
// (the generator's default bench), and its rover_from_camera.
CameraModel SyntheticCamera(int width = 640, int height = 512);
Pose3 SyntheticRoverFromCamera(double pan_deg = 0, double tilt_deg = -25, double mast_height_m = 1.5);

}  // namespace alper::stereo
