#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

namespace alper::tpt {

// The ground segment's product (paper section 3.1): tie-points, each an
// orbital landmark (a point of the orbital orthoimage, world frame W) with
// the matching visual feature in the rover's first left image, and isolated
// orbital landmarks (orbital only) from which the board segment creates
// local features when they come into view.
struct TiePoint {
  long long id = 0;
  Eigen::Vector2d point_in_world = Eigen::Vector2d::Zero();  // m, W
  double sigma_m = 0.25;    // 1-σ per axis of the orbital position (m)
  bool has_feature = false; // true: a tie-point; false: an isolated orbital landmark
  int frame = -1;           // dataset frame of the rover image (tie-points)
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // (u, v) in that left image, px,
                                                    // pixel centres on integers
  double sigma_px = 10;     // 1-σ per axis of the click (px)
};

struct TiePointSet {
  std::vector<TiePoint> points;
  int NumTiePoints() const;
  int NumOrbitalOnly() const;
  // The frame of the tie-points (-1 when there are none). All tie-points of
  // a set share it.
  int Frame() const;
};

// The tie-point file: CSV with header
//   id,kind,x,y,sigma_m,frame,u,v,sigma_px
// kind is "tie" (every column filled) or "orbital" (frame, u, v, sigma_px
// empty). x, y in metres in the world frame (docs/dataset-format.md), u, v in
// pixels of the left image of `frame`. A hand-written file in this format is
// accepted as the operator's. Readers throw alper::Error naming the file,
// line and column; ids are unique, sigmas > 0, tie-points share one frame.
TiePointSet ReadTiePoints(const std::string& path);
// Written atomically.
void WriteTiePoints(const std::string& path, const TiePointSet& set);

}  // namespace alper::tpt
