#include "alper/localizers/cm/rock_extraction.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"
#include "alper/core/rng.h"

namespace alper::cm {
namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

void Require(bool ok, const std::string& what, double value) {
  if (!ok) throw Error(what + ", got " + std::to_string(value));
}

struct CellPoint {
  float dx, dy, z;  // m, relative to the cell centre (dx, dy) and DEM height
};

// z = a dx + b dy + c + qxx dx^2 + qxy dx dy + qyy dy^2 in the cell's centred
// coordinates; the quadratic terms are zero but for ground_model kQuadratic.
struct Surface {
  double a = 0, b = 0, c = 0;
  double qxx = 0, qxy = 0, qyy = 0;
  double sigma = 0;  // robust spread of the residuals (m): noise + unmodelled relief
  bool valid = false;
  double Eval(double dx, double dy) const { return a * dx + b * dy + c + (qxx * dx + qxy * dy) * dx + qyy * dy * dy; }
};

bool PlaneFrom3(const CellPoint& p0, const CellPoint& p1, const CellPoint& p2, Surface* plane) {
  const double ux = p1.dx - p0.dx, uy = p1.dy - p0.dy, uz = p1.z - p0.z;
  const double vx = p2.dx - p0.dx, vy = p2.dy - p0.dy, vz = p2.z - p0.z;
  const double nx = uy * vz - uz * vy, ny = uz * vx - ux * vz, nz = ux * vy - uy * vx;
  // nz is twice the triangle's area in the horizontal plane: reject thin ones.
  if (std::abs(nz) < 1e-4) return false;
  plane->a = -nx / nz;
  plane->b = -ny / nz;
  plane->c = p0.z - plane->a * p0.dx - plane->b * p0.dy;
  return true;
}

// Least-squares plane through the points within tau of `ref` (every
// `stride`-th point), by the normal equations in centred coordinates.
bool LeastSquaresPlane(const CellPoint* pts, int n, int stride, const Surface& ref, double tau, Surface* out) {
  double sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0, sz = 0, sxz = 0, syz = 0;
  int used = 0;
  const float fa = static_cast<float>(ref.a), fb = static_cast<float>(ref.b), fc = static_cast<float>(ref.c);
  const float ftau = static_cast<float>(tau);
  for (int i = 0; i < n; i += stride) {
    const CellPoint& p = pts[i];
    if (std::abs(p.z - (fa * p.dx + fb * p.dy + fc)) > ftau) continue;
    sxx += p.dx * p.dx;
    sxy += p.dx * p.dy;
    syy += p.dy * p.dy;
    sx += p.dx;
    sy += p.dy;
    sz += p.z;
    sxz += p.dx * p.z;
    syz += p.dy * p.z;
    ++used;
  }
  if (used < 3) return false;
  Eigen::Matrix3d ata;
  ata << sxx, sxy, sx, sxy, syy, sy, sx, sy, used;
  const Eigen::Vector3d atb(sxz, syz, sz);
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(ata);
  if (ldlt.info() != Eigen::Success) return false;
  const Eigen::Vector3d x = ldlt.solve(atb);
  if (!x.allFinite()) return false;
  out->a = x(0);
  out->b = x(1);
  out->c = x(2);
  out->valid = true;
  return true;
}

// Robust residual spread (1.4826 MAD) of every `stride`-th point.
double ResidualSpread(const CellPoint* pts, int n, int stride, const Surface& s, std::vector<float>* scratch) {
  const float fa = static_cast<float>(s.a), fb = static_cast<float>(s.b), fc = static_cast<float>(s.c);
  const float fxx = static_cast<float>(s.qxx), fxy = static_cast<float>(s.qxy), fyy = static_cast<float>(s.qyy);
  scratch->clear();
  for (int i = 0; i < n; i += stride) {
    const CellPoint& p = pts[i];
    const float r = p.z - (fa * p.dx + fb * p.dy + fc) - ((fxx * p.dx + fxy * p.dy) * p.dx + fyy * p.dy * p.dy);
    scratch->push_back(std::abs(r));
  }
  std::nth_element(scratch->begin(), scratch->begin() + scratch->size() / 2, scratch->end());
  return 1.4826 * (*scratch)[scratch->size() / 2];
}

// Of a cell's n points, every ScoreStride-th scores hypotheses and gives
// the residual spread, every RefitStride-th enters the least-squares refits.
int ScoreStride(int n, const PlaneFitOptions& o) { return std::max(1, n / std::max(1, o.score_points)); }
int RefitStride(int n, const PlaneFitOptions& o) { return std::max(1, n / (2 * std::max(1, o.score_points))); }

Surface FitCellPlane(const CellPoint* pts, int n, double tau, const PlaneFitOptions& o, uint64_t seed,
                   std::vector<float>* scratch) {
  Surface best;
  int best_score = std::numeric_limits<int>::min();
  Rng rng(seed);
  const int stride = ScoreStride(n, o);
  const double max_slope2 = o.max_slope * o.max_slope;
  const float ftau = static_cast<float>(tau);
  // Scores in integer units of 1/4 inlier.
  const int below = static_cast<int>(std::lround(4 * o.below_penalty));
  for (int it = 0; it < o.ransac_iterations; ++it) {
    const int i0 = static_cast<int>(rng.UniformInt(n));
    const int i1 = static_cast<int>(rng.UniformInt(n));
    const int i2 = static_cast<int>(rng.UniformInt(n));
    if (i0 == i1 || i1 == i2 || i0 == i2) continue;
    Surface h;
    if (!PlaneFrom3(pts[i0], pts[i1], pts[i2], &h)) continue;
    if (h.a * h.a + h.b * h.b > max_slope2) continue;
    const float fa = static_cast<float>(h.a), fb = static_cast<float>(h.b), fc = static_cast<float>(h.c);
    int score = 0;
    for (int i = 0; i < n; i += stride) {
      const float r = pts[i].z - (fa * pts[i].dx + fb * pts[i].dy + fc);
      score += std::abs(r) <= ftau ? 4 : (r < -ftau ? -below : 0);
    }
    if (score > best_score) {
      best_score = score;
      best = h;
      best.valid = true;
    }
  }
  if (!best.valid) return best;
  const int ls_stride = RefitStride(n, o);
  for (int k = 0; k < o.refinement_iterations; ++k) {
    Surface refined;
    if (!LeastSquaresPlane(pts, n, ls_stride, best, tau, &refined)) break;
    if (refined.a * refined.a + refined.b * refined.b > max_slope2) break;
    best = refined;
  }
  best.sigma = ResidualSpread(pts, n, stride, best, scratch);
  return best;
}

// Quadratic ground of a cell, grown from its RANSAC plane: least-squares
// quadratics on the window's points within a band around the current
// surface, each refit selecting them again. The band is the larger of tau
// and 2.5 robust spreads of the window's residuals, on both sides: with a
// band of tau above and everything below (the plane's preference for the
// lowest ground), ground the quadratic does not quite follow (the quartic
// terms of a 3.75 m hill, stereo noise above tau) is cut off from above at
// every refit and the surface sinks under the ground, which then stands out
// as bumps (twice the kept blobs on p17_09_hilly, docs/cm.md). The quadratic
// terms carry a small ridge so that a window whose points do not span two
// dimensions (a DEM edge) stays near its plane. Returns false (the plane
// stays) when a refit fails or leaves the slope limit.
bool FitQuadratic(const std::vector<CellPoint>& window, double tau, double max_slope, int iterations,
                  std::vector<float>* scratch, Surface* ground) {
  constexpr double kBandSpreads = 2.5;
  constexpr double kRidge = 0.01;  // m^4 per point, against ~1 m^4 of dx^4 per point in a 3 m window
  if (window.size() < 12) return false;
  Surface s = *ground;
  for (int it = 0; it < iterations; ++it) {
    const double band =
        std::max(tau, kBandSpreads * ResidualSpread(window.data(), static_cast<int>(window.size()), 1, s, scratch));
    Eigen::Matrix<double, 6, 6> ata = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> atb = Eigen::Matrix<double, 6, 1>::Zero();
    int used = 0;
    for (const CellPoint& p : window) {
      if (std::abs(p.z - s.Eval(p.dx, p.dy)) > band) continue;
      const Eigen::Matrix<double, 6, 1> row(p.dx, p.dy, 1.0, p.dx * p.dx, p.dx * p.dy, p.dy * p.dy);
      ata.selfadjointView<Eigen::Lower>().rankUpdate(row);
      atb += row * p.z;
      ++used;
    }
    if (used < 12) return false;
    ata = ata.selfadjointView<Eigen::Lower>();
    for (int k = 3; k < 6; ++k) ata(k, k) += kRidge * used;
    const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(ata);
    if (ldlt.info() != Eigen::Success) return false;
    const Eigen::Matrix<double, 6, 1> x = ldlt.solve(atb);
    if (!x.allFinite() || x(0) * x(0) + x(1) * x(1) > max_slope * max_slope) return false;
    s.a = x(0), s.b = x(1), s.c = x(2), s.qxx = x(3), s.qxy = x(4), s.qyy = x(5);
  }
  *ground = s;
  return true;
}

}  // namespace

void DemNoiseModel::Check() const {
  Require(sigma0_m >= 0 && std::isfinite(sigma0_m), "DemNoiseModel: sigma0_m must be >= 0", sigma0_m);
  Require(per_m2 >= 0 && std::isfinite(per_m2), "DemNoiseModel: per_m2 must be >= 0", per_m2);
}

void PlaneFitOptions::Check() const {
  Require(ransac_iterations >= 1, "PlaneFitOptions: ransac_iterations must be >= 1", ransac_iterations);
  Require(score_points >= 3, "PlaneFitOptions: score_points must be >= 3", score_points);
  Require(inlier_threshold_m > 0, "PlaneFitOptions: inlier_threshold_m must be > 0", inlier_threshold_m);
  Require(inlier_threshold_sigmas >= 0, "PlaneFitOptions: inlier_threshold_sigmas must be >= 0",
          inlier_threshold_sigmas);
  Require(max_slope > 0, "PlaneFitOptions: max_slope must be > 0", max_slope);
  Require(below_penalty >= 0, "PlaneFitOptions: below_penalty must be >= 0", below_penalty);
  Require(refinement_iterations >= 0, "PlaneFitOptions: refinement_iterations must be >= 0",
          refinement_iterations);
}

void RockExtractionOptions::Check() const {
  Require(cell_size_m > 0 && std::isfinite(cell_size_m), "RockExtractionOptions: cell_size_m must be > 0",
          cell_size_m);
  Require(min_cell_valid_fraction >= 0 && min_cell_valid_fraction <= 1,
          "RockExtractionOptions: min_cell_valid_fraction must be in [0, 1]", min_cell_valid_fraction);
  Require(min_cell_points >= 3, "RockExtractionOptions: min_cell_points must be >= 3", min_cell_points);
  if (ground_model != GroundModel::kPlanes && ground_model != GroundModel::kQuadratic)
    throw Error("RockExtractionOptions: unknown ground_model " + std::to_string(static_cast<int>(ground_model)));
  Require(ground_margin_m >= 0 && ground_margin_m <= cell_size_m,
          "RockExtractionOptions: ground_margin_m must be in [0, cell_size_m]", ground_margin_m);
  Require(quadratic_iterations >= 1, "RockExtractionOptions: quadratic_iterations must be >= 1",
          quadratic_iterations);
  plane.Check();
  noise.Check();
  Require(height_threshold_m > 0, "RockExtractionOptions: height_threshold_m must be > 0", height_threshold_m);
  Require(height_threshold_sigmas >= 0, "RockExtractionOptions: height_threshold_sigmas must be >= 0",
          height_threshold_sigmas);
  Require(ground_window_m >= 0, "RockExtractionOptions: ground_window_m must be >= 0", ground_window_m);
  Require(opening_size_px >= 0 && opening_size_px <= 15,
          "RockExtractionOptions: opening_size_px must be in [0, 15]", opening_size_px);
  Require(min_diameter_m >= 0, "RockExtractionOptions: min_diameter_m must be >= 0", min_diameter_m);
  Require(max_diameter_m > min_diameter_m, "RockExtractionOptions: max_diameter_m must be > min_diameter_m",
          max_diameter_m);
  Require(min_height_m >= 0, "RockExtractionOptions: min_height_m must be >= 0", min_height_m);
  Require(max_height_m > min_height_m, "RockExtractionOptions: max_height_m must be > min_height_m",
          max_height_m);
  Require(min_height_ratio >= 0, "RockExtractionOptions: min_height_ratio must be >= 0", min_height_ratio);
  Require(min_peak_sigmas >= 0, "RockExtractionOptions: min_peak_sigmas must be >= 0", min_peak_sigmas);
  Require(max_elongation >= 1, "RockExtractionOptions: max_elongation must be >= 1", max_elongation);
  Require(min_range_m >= 0, "RockExtractionOptions: min_range_m must be >= 0", min_range_m);
  Require(max_range_m > min_range_m, "RockExtractionOptions: max_range_m must be > min_range_m", max_range_m);
  if (!sensor_in_level.allFinite()) throw Error("RockExtractionOptions: sensor_in_level must be finite");
  Require(position_sigma0_m > 0, "RockExtractionOptions: position_sigma0_m must be > 0", position_sigma0_m);
  Require(position_sigma_per_m2 >= 0, "RockExtractionOptions: position_sigma_per_m2 must be >= 0",
          position_sigma_per_m2);
}

namespace {

// The DEM's cell grid: geometry, the per-column and per-row offsets, and
// the valid points of each cell, contiguous per cell (offsets into points).
struct CellGrid {
  int width = 0, height = 0;
  double res = 0, x0 = 0, y0 = 0;  // x0, y0: the centre of pixel (0, 0)
  int cs = 0, gc = 0, gr = 0, ncell = 0;  // cell size (px), cells per row and column
  double sx = 0, sy = 0;                  // the sensor, in L
  // Per column / row: offset to the cell centre, squared offset to the sensor.
  std::vector<float> col_dx, col_ex2, row_dy, row_ey2;
  std::vector<int> col_cell;
  std::vector<int> offsets;
  std::vector<CellPoint> points;
  int rmin = 0, rmax = -1, cmin = 0, cmax = -1;  // bounding box of the valid pixels
  double cell_cx(int i) const { return x0 + ((i + 0.5) * cs - 0.5) * res; }
  double cell_cy(int j) const { return y0 - ((j + 0.5) * cs - 0.5) * res; }
};

CellGrid MakeGrid(const Raster& dem, const RockExtractionOptions& o) {
  CellGrid g;
  g.width = dem.data.cols;
  g.height = dem.data.rows;
  g.res = dem.georef.resolution_m;
  g.x0 = dem.georef.x0 + 0.5 * g.res;
  g.y0 = dem.georef.y0 - 0.5 * g.res;
  g.cs = std::max(2, static_cast<int>(std::lround(o.cell_size_m / g.res)));
  g.gc = (g.width + g.cs - 1) / g.cs;
  g.gr = (g.height + g.cs - 1) / g.cs;
  g.ncell = g.gc * g.gr;
  g.sx = o.sensor_in_level.x();
  g.sy = o.sensor_in_level.y();
  const double res = g.res, x0 = g.x0, y0 = g.y0, sx = g.sx, sy = g.sy;
  const int cs = g.cs;
  g.col_dx.resize(g.width);
  g.col_ex2.resize(g.width);
  g.row_dy.resize(g.height);
  g.row_ey2.resize(g.height);
  g.col_cell.resize(g.width);
  for (int c = 0; c < g.width; ++c) {
    g.col_cell[c] = c / cs;
    g.col_dx[c] = static_cast<float>(x0 + c * res - g.cell_cx(c / cs));
    g.col_ex2[c] = static_cast<float>((x0 + c * res - sx) * (x0 + c * res - sx));
  }
  for (int r = 0; r < g.height; ++r) {
    g.row_dy[r] = static_cast<float>(y0 - r * res - g.cell_cy(r / cs));
    g.row_ey2[r] = static_cast<float>((y0 - r * res - sy) * (y0 - r * res - sy));
  }
  return g;
}

// The valid points of each cell and their bounding box; the number of valid
// pixels.
int CollectPoints(const Raster& dem, CellGrid* grid) {
  CellGrid& g = *grid;
  const int width = g.width, height = g.height, cs = g.cs, gc = g.gc, ncell = g.ncell;
  g.offsets.assign(ncell + 1, 0);
  std::vector<int>& offsets = g.offsets;
  int rmin = height, rmax = -1, cmin = width, cmax = -1;
  for (int r = 0; r < height; ++r) {
    const float* z = dem.data.ptr<float>(r);
    int* row_cells = offsets.data() + 1 + (r / cs) * gc;
    int nrow = 0;
    for (int c = 0; c < width; ++c)
      if (std::isfinite(z[c])) {
        ++row_cells[g.col_cell[c]];
        ++nrow;
        cmin = std::min(cmin, c);
        cmax = std::max(cmax, c);
      }
    if (nrow) {
      rmin = std::min(rmin, r);
      rmax = r;
    }
  }
  for (int k = 0; k < ncell; ++k) offsets[k + 1] += offsets[k];
  g.rmin = rmin, g.rmax = rmax, g.cmin = cmin, g.cmax = cmax;
  if (offsets[ncell] == 0) return 0;
  g.points.resize(offsets[ncell]);
  std::vector<int> fill(offsets.begin(), offsets.end() - 1);
  for (int r = rmin; r <= rmax; ++r) {
    const float* z = dem.data.ptr<float>(r);
    int* frow = fill.data() + (r / cs) * gc;
    const float dy = g.row_dy[r];
    for (int c = cmin; c <= cmax; ++c)
      if (std::isfinite(z[c])) g.points[frow[g.col_cell[c]]++] = {g.col_dx[c], dy, z[c]};
  }
  return offsets[ncell];
}

// One RANSAC ground plane per cell, grown into a quadratic over the cell
// and its margin for ground_model kQuadratic; the cells fitted in *fitted.
std::vector<Surface> FitGround(const CellGrid& g, const RockExtractionOptions& o, std::vector<float>* scratch,
                               int* fitted) {
  const int gc = g.gc, gr = g.gr, cs = g.cs;
  const std::vector<int>& offsets = g.offsets;
  const std::vector<CellPoint>& points = g.points;
  std::vector<Surface> planes(g.ncell);
  std::vector<CellPoint> window;
  const int full_cell = cs * cs;
  const double cell_m = cs * g.res;
  const float half_window = static_cast<float>(0.5 * cell_m + o.ground_margin_m);
  const int ls_stride_full = RefitStride(full_cell, o.plane);
  for (int j = 0; j < gr; ++j)
    for (int i = 0; i < gc; ++i) {
      const int k = j * gc + i;
      const int n = offsets[k + 1] - offsets[k];
      if (n < o.min_cell_points || n < o.min_cell_valid_fraction * full_cell) continue;
      const double range = std::hypot(g.cell_cx(i) - g.sx, g.cell_cy(j) - g.sy);
      const double tau = std::max(o.plane.inlier_threshold_m, o.plane.inlier_threshold_sigmas * o.noise.Sigma(range));
      const CellPoint* pts = points.data() + offsets[k];
      planes[k] = FitCellPlane(pts, n, tau, o.plane, 0x9E3779B9u + k, scratch);
      if (!planes[k].valid) continue;
      ++*fitted;
      if (o.ground_model != GroundModel::kQuadratic) continue;
      // The window's points in this cell's coordinates, every few pixels.
      window.clear();
      for (int jj = std::max(0, j - 1); jj <= std::min(gr - 1, j + 1); ++jj)
        for (int ii = std::max(0, i - 1); ii <= std::min(gc - 1, i + 1); ++ii) {
          const int kk = jj * gc + ii;
          const float ox = static_cast<float>((ii - i) * cell_m), oy = static_cast<float>((j - jj) * cell_m);
          for (int p = offsets[kk]; p < offsets[kk + 1]; p += ls_stride_full) {
            const CellPoint q{points[p].dx + ox, points[p].dy + oy, points[p].z};
            if (std::abs(q.dx) <= half_window && std::abs(q.dy) <= half_window) window.push_back(q);
          }
        }
      if (FitQuadratic(window, tau, o.plane.max_slope, o.quadratic_iterations, scratch, &planes[k]))
        planes[k].sigma = ResidualSpread(pts, n, ScoreStride(n, o.plane), planes[k], scratch);
    }
  return planes;
}

// The heights above the ground and the rock mask, on the bounding box of
// the valid pixels, with what the thresholds read.
struct HeightMap {
  cv::Mat1f hmap;
  cv::Mat1b mask;
  std::vector<float> cell_sigma;  // per cell, the ground's noise (-1: no plane)
  float max_r2 = 0, h_thr = 0, k_thr = 0, model0 = 0, model2 = 0;
  // Whether a pixel of height h at squared range r2 over ground of noise
  // cell_sigma is rock.
  bool Rock(float h, float r2, float cell_sigma) const {
    if (r2 > max_r2) return false;
    return h >= k_thr * std::max(cell_sigma, model0 + model2 * r2);
  }
};

// Height above the blended planes and the first mask. Per row, the
// surfaces of the two cell rows are reduced to a quadratic along x (their y
// terms are constant along the row); invalid ones get zero weight.
HeightMap HeightsAboveGround(const Raster& dem, const CellGrid& g, const std::vector<Surface>& planes,
                             const RockExtractionOptions& o) {
  const int width = g.width, cs = g.cs, gc = g.gc, gr = g.gr;
  const int rmin = g.rmin, rmax = g.rmax, cmin = g.cmin, cmax = g.cmax;
  const double res = g.res, x0 = g.x0, y0 = g.y0;
  const int rw = cmax - cmin + 1, rh = rmax - rmin + 1;
  HeightMap hm;
  hm.hmap = cv::Mat1f(rh, rw, std::numeric_limits<float>::quiet_NaN());
  hm.mask = cv::Mat1b(rh, rw, static_cast<uchar>(0));
  hm.cell_sigma.assign(g.ncell, -1.f);
  for (int k = 0; k < g.ncell; ++k)
    if (planes[k].valid) hm.cell_sigma[k] = static_cast<float>(planes[k].sigma);
  hm.max_r2 = static_cast<float>(std::pow(o.max_range_m + 0.5 * o.max_diameter_m, 2));
  hm.h_thr = static_cast<float>(o.height_threshold_m);
  hm.k_thr = static_cast<float>(o.height_threshold_sigmas);
  hm.model0 = static_cast<float>(o.noise.sigma0_m);
  hm.model2 = static_cast<float>(o.noise.per_m2);
  // Column-wise blending data: neighbouring cell columns and weights.
  std::vector<int> col_i0(width), col_i1(width);
  std::vector<float> col_fu(width), col_dx0(width), col_dx1(width);
  for (int c = 0; c < width; ++c) {
    const double u = (c + 0.5) / cs - 0.5;
    int i0 = static_cast<int>(std::floor(u));
    double fu = u - i0;
    int i1 = i0 + 1;
    if (i0 < 0) { i0 = 0; fu = 0; }
    if (i1 >= gc) i1 = gc - 1;
    col_i0[c] = i0;
    col_i1[c] = i1;
    col_fu[c] = static_cast<float>(fu);
    col_dx0[c] = static_cast<float>(x0 + c * res - g.cell_cx(i0));
    col_dx1[c] = static_cast<float>(x0 + c * res - g.cell_cx(i1));
  }
  std::vector<float> pq0(gc), pa0(gc), po0(gc), ps0(gc), pv0(gc), pq1(gc), pa1(gc), po1(gc), ps1(gc), pv1(gc);
  for (int r = rmin; r <= rmax; ++r) {
    const float* z = dem.data.ptr<float>(r);
    float* hrow = hm.hmap.ptr<float>(r - rmin) - cmin;
    uchar* mrow = hm.mask.ptr<uchar>(r - rmin) - cmin;
    const double v = (r + 0.5) / cs - 0.5;
    int j0 = static_cast<int>(std::floor(v));
    float fv = static_cast<float>(v - j0);
    int j1 = j0 + 1;
    if (j0 < 0) { j0 = 0; fv = 0; }
    if (j1 >= gr) j1 = gr - 1;
    const double dy0 = y0 - r * res - g.cell_cy(j0), dy1 = y0 - r * res - g.cell_cy(j1);
    bool any = false;
    for (int i = 0; i < gc; ++i) {
      const Surface& q0 = planes[j0 * gc + i];
      const Surface& q1 = planes[j1 * gc + i];
      pq0[i] = static_cast<float>(q0.qxx);
      pa0[i] = static_cast<float>(q0.a + q0.qxy * dy0);
      po0[i] = static_cast<float>(q0.b * dy0 + q0.c + q0.qyy * dy0 * dy0);
      ps0[i] = static_cast<float>(q0.sigma);
      pv0[i] = q0.valid ? 1.f : 0.f;
      pq1[i] = static_cast<float>(q1.qxx);
      pa1[i] = static_cast<float>(q1.a + q1.qxy * dy1);
      po1[i] = static_cast<float>(q1.b * dy1 + q1.c + q1.qyy * dy1 * dy1);
      ps1[i] = static_cast<float>(q1.sigma);
      pv1[i] = q1.valid ? 1.f : 0.f;
      any |= q0.valid || q1.valid;
    }
    if (!any) continue;
    const float ey2 = g.row_ey2[r];
    for (int c = cmin; c <= cmax; ++c) {
      if (!std::isfinite(z[c])) continue;
      const int i0 = col_i0[c], i1 = col_i1[c];
      const float fu = col_fu[c], dx0 = col_dx0[c], dx1 = col_dx1[c];
      const float w00 = (1 - fu) * (1 - fv) * pv0[i0], w01 = fu * (1 - fv) * pv0[i1];
      const float w10 = (1 - fu) * fv * pv1[i0], w11 = fu * fv * pv1[i1];
      float wsum = w00 + w01 + w10 + w11;
      // Each surface along the row: (pq dx + pa) dx + po.
      const float g00 = (pq0[i0] * dx0 + pa0[i0]) * dx0 + po0[i0], g01 = (pq0[i1] * dx1 + pa0[i1]) * dx1 + po0[i1];
      const float g10 = (pq1[i0] * dx0 + pa1[i0]) * dx0 + po1[i0], g11 = (pq1[i1] * dx1 + pa1[i1]) * dx1 + po1[i1];
      float acc = w00 * g00 + w01 * g01 + w10 * g10 + w11 * g11;
      float sacc = w00 * ps0[i0] + w01 * ps0[i1] + w10 * ps1[i0] + w11 * ps1[i1];
      if (wsum <= 0) {
        // Only invalid neighbours carry weight: any valid one, unweighted.
        const float u00 = pv0[i0], u01 = pv0[i1], u10 = pv1[i0], u11 = pv1[i1];
        wsum = u00 + u01 + u10 + u11;
        if (wsum <= 0) continue;
        acc = u00 * g00 + u01 * g01 + u10 * g10 + u11 * g11;
        sacc = u00 * ps0[i0] + u01 * ps0[i1] + u10 * ps1[i0] + u11 * ps1[i1];
      }
      const float h = z[c] - acc / wsum;
      hrow[c] = h;
      if (h < hm.h_thr) continue;
      if (hm.Rock(h, g.col_ex2[c] + ey2, sacc / wsum)) mrow[c] = 255;
    }
  }
  return hm;
}

// Local ground refinement: the planes do not follow relief shorter than a
// cell (micro-relief). The mean residual of the ground pixels (not rock, as
// far as the first mask says) over ground_window_m, computed on blocks of
// 3x3 pixels, is subtracted; the noise is re-estimated per cell; the
// threshold is applied again.
void RefineLocalGround(const CellGrid& g, const std::vector<Surface>& planes, const RockExtractionOptions& o,
                       std::vector<float>* scratch, HeightMap* hm) {
  const int cs = g.cs, gc = g.gc, gr = g.gr;
  const int rmin = g.rmin, rmax = g.rmax, cmin = g.cmin, cmax = g.cmax;
  const int rw = cmax - cmin + 1, rh = rmax - rmin + 1;
  cv::Mat1f& hmap = hm->hmap;
  cv::Mat1b& mask = hm->mask;
  const int b = 3;
  const int bw = (rw + b - 1) / b, bh = (rh + b - 1) / b;
  cv::Mat1b near_rock;
  cv::dilate(mask, near_rock, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(5, 5)));
  cv::Mat1f e(bh, bw, 0.f), m(bh, bw, 0.f);
  for (int r = 0; r < rh; ++r) {
    const float* hrow = hmap.ptr<float>(r);
    const uchar* nr = near_rock.ptr<uchar>(r);
    float* er = e.ptr<float>(r / b);
    float* mr = m.ptr<float>(r / b);
    for (int c = 0; c < rw; ++c)
      if (!nr[c] && std::isfinite(hrow[c])) {
        er[c / 3] += hrow[c];
        mr[c / 3] += 1.f;
      }
  }
  const int kb = std::max(1, 2 * static_cast<int>(std::lround(0.5 * o.ground_window_m / (b * g.res))) + 1);
  cv::boxFilter(e, e, -1, cv::Size(kb, kb), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  cv::boxFilter(m, m, -1, cv::Size(kb, kb), cv::Point(-1, -1), false, cv::BORDER_CONSTANT);
  const float min_support = 0.25f * kb * kb * b * b;
  std::vector<float> corr(bw);
  std::vector<int> col_block(rw);
  for (int c = 0; c < rw; ++c) col_block[c] = c / b;
  for (int r = 0; r < rh; ++r) {
    if (r % b == 0) {
      const float* er = e.ptr<float>(r / b);
      const float* mr = m.ptr<float>(r / b);
      for (int k = 0; k < bw; ++k) corr[k] = mr[k] >= min_support ? er[k] / mr[k] : 0.f;
    }
    float* hrow = hmap.ptr<float>(r);
    for (int c = 0; c < rw; ++c) hrow[c] -= corr[col_block[c]];  // NaN stays NaN
  }
  // Noise per cell: robust spread of the refined heights of ground pixels.
  for (int j = 0; j < gr; ++j)
    for (int i = 0; i < gc; ++i) {
      if (!planes[j * gc + i].valid) continue;
      scratch->clear();
      const int r0 = std::max(j * cs, rmin), r1 = std::min((j + 1) * cs, rmax + 1);
      const int c0 = std::max(i * cs, cmin), c1 = std::min((i + 1) * cs, cmax + 1);
      for (int r = r0; r < r1; r += 2) {
        const float* hrow = hmap.ptr<float>(r - rmin) - cmin;
        const uchar* nr = near_rock.ptr<uchar>(r - rmin) - cmin;
        for (int c = c0; c < c1; c += 2)
          if (!nr[c] && std::isfinite(hrow[c])) scratch->push_back(std::abs(hrow[c]));
      }
      if (scratch->size() < 8) continue;
      std::nth_element(scratch->begin(), scratch->begin() + scratch->size() / 2, scratch->end());
      hm->cell_sigma[j * gc + i] = 1.4826f * (*scratch)[scratch->size() / 2];
    }
  for (int r = rmin; r <= rmax; ++r) {
    const float* hrow = hmap.ptr<float>(r - rmin) - cmin;
    uchar* mrow = mask.ptr<uchar>(r - rmin) - cmin;
    const float* crow = hm->cell_sigma.data() + (r / cs) * gc;
    const float ey2 = g.row_ey2[r];
    for (int c = cmin; c <= cmax; ++c) {
      mrow[c] = 0;
      if (!(hrow[c] >= hm->h_thr)) continue;  // also skips NaN
      if (hm->Rock(hrow[c], g.col_ex2[c] + ey2, crow[g.col_cell[c]])) mrow[c] = 255;
    }
  }
}

// The opening: the union of the k x k squares inside the mask. OpenCV
// places the kernel by its anchor in the erosion and in the dilation alike
// (cv::morphologyEx too), so with an even k the dilation takes the
// reflected anchor: with the same one the mask comes out a pixel up and
// left of the heights, and blobs read their neighbours' heights (NaN ones
// at the DEM's edges).
void OpenMask(int k, cv::Mat1b* mask) {
  const int a = k % 2 == 0 ? k / 2 - 1 : k / 2;
  const cv::Mat square = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k));
  cv::erode(*mask, *mask, square, cv::Point(a, a));
  cv::dilate(*mask, *mask, square, cv::Point(k - 1 - a, k - 1 - a));
}

// A blob's candidate: its height-weighted centre, its diameter across the
// line of sight, height, shape and noise (the pixels of `blob` index the
// height map's box, rw wide).
RockCandidate MeasureBlob(const std::vector<int>& blob, const CellGrid& g, const HeightMap& hm,
                          const RockExtractionOptions& o) {
  const int rmin = g.rmin, cmin = g.cmin;
  const int rw = g.cmax - cmin + 1, rh = g.rmax - rmin + 1;
  const double res = g.res;
  const cv::Mat1f& hmap = hm.hmap;
  const cv::Mat1b& mask = hm.mask;
  double sw = 0, swx = 0, swy = 0, sxs = 0, sys = 0, sxx = 0, syy = 0, sxy = 0, hmax = 0, smax = 0;
  double rim_sum = 0;
  int rim_n = 0;
  for (const int p : blob) {
    const int lr = p / rw, lc = p % rw;
    auto ground = [&](int r, int c) { return r < 0 || r >= rh || c < 0 || c >= rw || !mask(r, c); };
    if (ground(lr - 1, lc) || ground(lr + 1, lc) || ground(lr, lc - 1) || ground(lr, lc + 1)) {
      rim_sum += hmap(lr, lc);
      ++rim_n;
    }
    const int rr = p / rw + rmin, cc = p % rw + cmin;
    const double x = g.x0 + cc * res, y = g.y0 - rr * res;
    const double h = hmap(p / rw, p % rw);
    const float r2 = g.col_ex2[cc] + g.row_ey2[rr];
    smax = std::max(smax, static_cast<double>(std::max(hm.cell_sigma[(rr / g.cs) * g.gc + cc / g.cs],
                                                       hm.model0 + hm.model2 * r2)));
    sw += h;
    swx += h * x;
    swy += h * y;
    sxs += x;
    sys += y;
    sxx += x * x;
    syy += y * y;
    sxy += x * y;
    hmax = std::max(hmax, h);
  }
  const double n = static_cast<double>(blob.size());
  const Eigen::Vector2d mean(sxs / n, sys / n);
  Eigen::Matrix2d cov;
  cov << sxx / n - mean.x() * mean.x(), sxy / n - mean.x() * mean.y(), sxy / n - mean.x() * mean.y(),
      syy / n - mean.y() * mean.y();
  cov += (res * res / 12.0) * Eigen::Matrix2d::Identity();
  RockCandidate rc;
  rc.point_in_level = sw > 0 ? Eigen::Vector2d(swx / sw, swy / sw) : mean;
  const Eigen::Vector2d ray = rc.point_in_level - o.sensor_in_level;
  rc.range_m = ray.norm();
  const Eigen::Vector2d across =
      rc.range_m > 1e-6 ? Eigen::Vector2d(-ray.y(), ray.x()) / rc.range_m : Eigen::Vector2d(0, 1);
  const double thr = std::max(o.height_threshold_m, o.height_threshold_sigmas * smax);
  rc.noise_sigma_m = smax;
  // The blob is the part of the rock above the threshold: for a dome of
  // height H it is sqrt(1 - (thr/H)^2) of the footprint; undo that.
  const double grow = hmax > thr ? std::min(1.5, 1.0 / std::sqrt(1.0 - (thr / hmax) * (thr / hmax))) : 1.5;
  rc.diameter_m = 4.0 * std::sqrt(std::max(0.0, across.dot(cov * across))) * grow;
  rc.height_m = hmax;
  rc.area_m2 = n * res * res;
  rc.rim_ratio = hmax > 0 && rim_n > 0 ? rim_sum / rim_n / hmax : 0;
  rc.fill_ratio = hmax > 0 ? sw / n / hmax : 0;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  rc.elongation = std::sqrt(es.eigenvalues()(1) / std::max(es.eigenvalues()(0), 1e-12));
  rc.sigma_m = o.position_sigma0_m + o.position_sigma_per_m2 * rc.range_m * rc.range_m;
  return rc;
}

// "kept", or the rule a candidate fails (counted in the report).
const char* Verdict(const RockCandidate& rc, const RockExtractionOptions& o, RockExtractionReport* report) {
  if (rc.range_m < o.min_range_m || rc.range_m > o.max_range_m) {
    ++report->rejected_range;
    return "range";
  }
  if (rc.diameter_m < o.min_diameter_m || rc.diameter_m > o.max_diameter_m) {
    ++report->rejected_size;
    return "diameter";
  }
  if (rc.height_m < o.min_height_m || rc.height_m > o.max_height_m || rc.height_m < o.min_height_ratio * rc.diameter_m ||
      rc.height_m < o.min_peak_sigmas * rc.noise_sigma_m) {
    ++report->rejected_height;
    return "height";
  }
  if (rc.elongation > o.max_elongation) {
    ++report->rejected_shape;
    return "elongation";
  }
  return "kept";
}

// Connected components (8-connectivity) of the sparse mask by flood fill
// (the cost follows the rock pixels, not the grid), each measured and
// judged: the kept ones into *out.
void ExtractBlobs(const CellGrid& g, const HeightMap& hm, const RockExtractionOptions& o,
                  RockExtractionReport* report, std::vector<RockCandidate>* out, RockExtractionDebug* debug) {
  const int rw = g.cmax - g.cmin + 1, rh = g.rmax - g.rmin + 1;
  const double res = g.res;
  cv::Mat1b todo = hm.mask.clone();
  std::vector<int> blob, stack;
  for (int r0 = 0; r0 < rh; ++r0) {
    uchar* trow = todo.ptr<uchar>(r0);
    for (int c0 = 0; c0 < rw; ++c0) {
      if (!trow[c0]) continue;
      blob.clear();
      stack.assign(1, r0 * rw + c0);
      trow[c0] = 0;
      int bx0 = c0, bx1 = c0, by0 = r0, by1 = r0;
      while (!stack.empty()) {
        const int p = stack.back();
        stack.pop_back();
        blob.push_back(p);
        const int pr = p / rw, pc = p % rw;
        bx0 = std::min(bx0, pc);
        bx1 = std::max(bx1, pc);
        by0 = std::min(by0, pr);
        by1 = std::max(by1, pr);
        for (int dr = -1; dr <= 1; ++dr) {
          const int qr = pr + dr;
          if (qr < 0 || qr >= rh) continue;
          uchar* qrow = todo.ptr<uchar>(qr);
          for (int dc = -1; dc <= 1; ++dc) {
            const int qc = pc + dc;
            if (qc < 0 || qc >= rw || !qrow[qc]) continue;
            qrow[qc] = 0;
            stack.push_back(qr * rw + qc);
          }
        }
      }
      ++report->blobs;
      const int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
      // Cheap pre-rejection on the bounding box: far too big or too small.
      const double box_diag = std::hypot(bw, bh) * res;
      if (box_diag > 2.0 * o.max_diameter_m || std::max(bw, bh) * res < 0.5 * o.min_diameter_m) {
        ++report->rejected_size;
        continue;
      }
      const RockCandidate rc = MeasureBlob(blob, g, hm, o);
      const char* verdict = Verdict(rc, o, report);
      if (verdict[0] == 'k') out->push_back(rc);
      if (debug) {
        debug->blobs.push_back(rc);
        debug->verdicts.push_back(verdict);
      }
    }
  }
}

}  // namespace

std::vector<RockCandidate> ExtractRocks(const Raster& dem, const RockExtractionOptions& o,
                                        RockExtractionReport* report_out, RockExtractionDebug* debug) {
  o.Check();
  dem.georef.Validate("local DEM");
  if (dem.data.rows != dem.georef.height || dem.data.cols != dem.georef.width)
    throw Error("ExtractRocks: DEM data is " + std::to_string(dem.data.cols) + "x" +
                std::to_string(dem.data.rows) + " but its georef says " +
                std::to_string(dem.georef.width) + "x" + std::to_string(dem.georef.height));
  RockExtractionReport report;
  std::vector<RockCandidate> out;
  const auto t0 = Clock::now();
  auto finish = [&]() {
    report.candidates = static_cast<int>(out.size());
    if (report.valid_pixels == 0)
      report.message = "no valid DEM pixel";
    else if (report.fitted_cells == 0)
      report.message = "no cell with enough valid pixels for a ground plane";
    else if (out.empty())
      report.message = "no blob meets the rock requirements (" + std::to_string(report.blobs) + " blobs)";
    report.total_ms = Ms(t0, Clock::now());
    if (report_out) *report_out = report;
    return out;
  };

  CellGrid g = MakeGrid(dem, o);
  report.cells = g.ncell;
  report.valid_pixels = CollectPoints(dem, &g);
  if (report.valid_pixels == 0) {
    report.grid_ms = Ms(t0, Clock::now());
    return finish();
  }
  const auto t1 = Clock::now();
  report.grid_ms = Ms(t0, t1);

  std::vector<float> scratch;
  const std::vector<Surface> planes = FitGround(g, o, &scratch, &report.fitted_cells);
  const auto t2 = Clock::now();
  report.plane_ms = Ms(t1, t2);

  HeightMap hm = HeightsAboveGround(dem, g, planes, o);
  if (o.ground_window_m > 0) RefineLocalGround(g, planes, o, &scratch, &hm);
  if (o.opening_size_px > 1) OpenMask(o.opening_size_px, &hm.mask);
  ExtractBlobs(g, hm, o, &report, &out, debug);
  report.blob_ms = Ms(t2, Clock::now());
  if (debug) {
    const int rw = g.cmax - g.cmin + 1, rh = g.rmax - g.rmin + 1;
    debug->height_above_ground = cv::Mat1f(g.height, g.width, std::numeric_limits<float>::quiet_NaN());
    debug->mask = cv::Mat1b(g.height, g.width, static_cast<uchar>(0));
    hm.hmap.copyTo(debug->height_above_ground(cv::Rect(g.cmin, g.rmin, rw, rh)));
    hm.mask.copyTo(debug->mask(cv::Rect(g.cmin, g.rmin, rw, rh)));
  }
  return finish();
}

}  // namespace alper::cm
