#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "localizers/common/landmarks.h"

namespace alper::cm {

// The orbital landmark network (ground segment output) with a uniform grid for
// radius and nearest-neighbour queries.
class OrbitalNetwork {
 public:
  OrbitalNetwork() = default;
  // Throws alper::Error on a non-finite position or sigma_m <= 0.
  explicit OrbitalNetwork(std::vector<loc::OrbitalLandmark> landmarks, double cell_m = 2.0);

  const std::vector<loc::OrbitalLandmark>& landmarks() const { return landmarks_; }
  size_t size() const { return landmarks_.size(); }
  bool empty() const { return landmarks_.empty(); }
  const Eigen::Vector2d& point(int i) const { return points_[i]; }

  // Indices of the landmarks within `radius_m` of `p` (appended).
  void Near(const Eigen::Vector2d& p, double radius_m, std::vector<int>* out) const;
  // Nearest landmark within `radius_m`, or -1; its squared distance in *d2.
  int Nearest(const Eigen::Vector2d& p, double radius_m, double* d2) const;
  // Landmarks per m^2 over the bounding box of the network (0 if empty).
  double density_per_m2() const { return density_; }

 private:
  int CellIndex(int i, int j) const { return j * nx_ + i; }
  // Grid cells covering the box of half-side `radius` around p; false when none.
  bool CellRange(const Eigen::Vector2d& p, double radius, int* i0, int* i1, int* j0, int* j1) const;
  std::vector<loc::OrbitalLandmark> landmarks_;
  double cell_ = 2.0, x0_ = 0, y0_ = 0, density_ = 0;
  int nx_ = 0, ny_ = 0;
  std::vector<int> cell_start_, cell_items_;  // CSR grid, cells in row-major order
  std::vector<Eigen::Vector2d> points_;      // landmarks_[k].point_in_world, packed for the queries
};

struct TripletIndexOptions {
  double min_side_m = 1.0;       // shortest side of an indexed triangle (m)
  double max_side_m = 16.0;      // longest side (m): the extent of a local network
  double min_angle_deg = 12.0;   // smallest angle: near-collinear triplets match anything
  double bin_m = 0.25;           // side-length bin of the lookup grid (m)
  size_t max_entries = 6000000;  // memory cap (3 entries per triangle, 20 bytes each)
  void Check() const;
};

// Index of the orbital triangles on their side lengths, for DARCES: each
// triangle (i, j, k) of landmarks inside a region of interest, vertices in
// counter-clockwise order, is stored under its three cyclic rotations; the
// side lengths (|v0 v1|, |v1 v2|, |v2 v0|) key a 2D bin grid on the first two
// sides, entries of a bin sorted by the third. A query binary-searches the
// third side's range in the bins of the tolerance box: its cost is about the
// number of answers, not a scan of all triplets.
class TripletIndex {
 public:
  struct Entry {
    float s01, s12, s20;  // side lengths (m)
    int32_t v0, v1, v2;   // landmark indices, counter-clockwise
  };

  // Indexes the triangles whose three vertices lie within `roi_radius_m` of
  // `roi_centre`. Returns false (and says why in *message) when the cap
  // max_entries would be exceeded; the index is then empty.
  bool Build(const OrbitalNetwork& network, const Eigen::Vector2d& roi_centre, double roi_radius_m,
             const TripletIndexOptions& options, std::string* message = nullptr);

  // Calls visit(const Entry&) for every entry with |s01 - a| <= ta,
  // |s12 - b| <= tb and |s20 - c| <= tc.
  template <typename Visit>
  void Query(double a, double b, double c, double ta, double tb, double tc, Visit&& visit) const;

  size_t size() const { return entries_.size(); }
  int num_landmarks() const { return num_landmarks_; }
  const Eigen::Vector2d& roi_centre() const { return roi_centre_; }
  double roi_radius_m() const { return roi_radius_m_; }
  bool built() const { return built_; }
  // True when a disk (centre, radius) lies inside the indexed region.
  bool Covers(const Eigen::Vector2d& centre, double radius_m) const {
    return built_ && (centre - roi_centre_).norm() + radius_m <= roi_radius_m_;
  }

 private:
  std::vector<Entry> entries_;        // sorted by bin of (s01, s12)
  std::vector<uint32_t> bin_start_;   // nb * nb + 1
  int nb_ = 0;
  double bin_ = 0.25;
  int num_landmarks_ = 0;
  bool built_ = false;
  Eigen::Vector2d roi_centre_ = Eigen::Vector2d::Zero();
  double roi_radius_m_ = 0;
};

template <typename Visit>
void TripletIndex::Query(double a, double b, double c, double ta, double tb, double tc,
                         Visit&& visit) const {
  if (entries_.empty()) return;
  const int a0 = std::max(0, static_cast<int>((a - ta) / bin_));
  const int a1 = std::min(nb_ - 1, static_cast<int>((a + ta) / bin_));
  const int b0 = std::max(0, static_cast<int>((b - tb) / bin_));
  const int b1 = std::min(nb_ - 1, static_cast<int>((b + tb) / bin_));
  const float clo = static_cast<float>(c - tc), chi = static_cast<float>(c + tc);
  for (int ia = a0; ia <= a1; ++ia)
    for (int ib = b0; ib <= b1; ++ib) {
      const Entry* first = entries_.data() + bin_start_[ia * nb_ + ib];
      const Entry* last = entries_.data() + bin_start_[ia * nb_ + ib + 1];
      first = std::lower_bound(first, last, clo, [](const Entry& e, float v) { return e.s20 < v; });
      for (const Entry* en = first; en != last && en->s20 <= chi; ++en)
        if (std::abs(en->s01 - a) <= ta && std::abs(en->s12 - b) <= tb) visit(*en);
    }
}

}  // namespace alper::cm
