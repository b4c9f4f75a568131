#include "alper/localizers/dicor/zncc_search.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

#include "alper/core/error.h"

namespace alper::dicor {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr int kLevelPadPx = 4;  // readable columns past a level image's right edge

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

std::string Fmt(const char* format, double a, double b = 0, double c = 0, double d = 0,
                double e = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, format, a, b, c, d, e);
  return buf;
}

// Variance of the size x size window at (r, c) from the integral images
// (inv_n = 1 / size^2): the one formula of the map and of the scorer.
inline double WindowVariance(const double* sum, const double* sq, size_t istride, int r, int c,
                             int size, double inv_n) {
  const size_t a = r * istride + c, b = a + size, cc = (r + size) * istride + c, d = cc + size;
  const double s1 = sum[d] - sum[b] - sum[cc] + sum[a];
  const double s2 = sq[d] - sq[b] - sq[cc] + sq[a];
  const double mean = s1 * inv_n;
  return s2 * inv_n - mean * mean;
}

OrbitalReference::Level MakeLevel(const cv::Mat1f& image, int factor, double resolution_m,
                                  int window_px = 0) {
  OrbitalReference::Level l;
  l.factor = factor;
  l.resolution_m = resolution_m;
  // Zero columns past the right edge, so that a sample's rows can be read a
  // SIMD width at a time (SampleSet::pitch) at every shift.
  cv::Mat1f padded(image.rows, image.cols + kLevelPadPx, 0.f);
  image.copyTo(padded(cv::Rect(0, 0, image.cols, image.rows)));
  l.image = padded(cv::Rect(0, 0, image.cols, image.rows));
  cv::integral(l.image, l.sum, l.sqsum, CV_64F, CV_64F);
  if (window_px > 0 && window_px <= image.rows && window_px <= image.cols) {
    l.window_px = window_px;
    l.window_var = cv::Mat1d(image.rows - window_px + 1, image.cols - window_px + 1);
    const double inv_n = 1.0 / (window_px * window_px);
    const double *sum = l.sum.ptr<double>(0), *sq = l.sqsum.ptr<double>(0);
    for (int r = 0; r < l.window_var.rows; ++r)
      for (int c = 0; c < l.window_var.cols; ++c)
        l.window_var(r, c) = WindowVariance(sum, sq, l.sum.step1(), r, c, window_px, inv_n);
    l.window_sd = cv::Mat1d(l.window_var.size());
    std::transform(l.window_var.begin(), l.window_var.end(), l.window_sd.begin(),
                   [](double v) { return std::sqrt(v); });
  }
  return l;
}

// Block average of the valid pixels; a coarse pixel is valid when at least
// half of its block is.
void Downsample(const cv::Mat1f& image, const cv::Mat1b& valid, int f, cv::Mat1f* out_image,
                cv::Mat1b* out_valid) {
  const int rows = image.rows / f, cols = image.cols / f;
  *out_image = cv::Mat1f(rows, cols, 0.f);
  *out_valid = cv::Mat1b(rows, cols, uchar(0));
  const int need = (f * f + 1) / 2;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      double s = 0;
      int n = 0;
      for (int i = 0; i < f; ++i)
        for (int j = 0; j < f; ++j)
          if (valid(r * f + i, c * f + j)) {
            s += image(r * f + i, c * f + j);
            ++n;
          }
      if (n >= need) {
        (*out_image)(r, c) = static_cast<float>(s / n);
        (*out_valid)(r, c) = 255;
      }
    }
}

// Samples of one pyramid level: zero-mean values (0 where invalid) and
// 1 / (|m - mean| sqrt(n)), so that a ZNCC is cross * inv_norm / orbital_std.
// A sample's rows are `pitch` values apart, zeros past `size`: the 6 px
// coarse samples are read as rows of 8, two SIMD registers wide.
struct SampleSet {
  int size = 0, pitch = 0;
  std::vector<int> col, row;
  std::vector<float> inv_norm;
  std::vector<float> values;  // size * pitch per sample
  int min_col = 0, max_col_end = 0, min_row = 0, max_row_end = 0;
  int count() const { return static_cast<int>(col.size()); }
};

SampleSet MakeSamples(const cv::Mat1f& image, const cv::Mat1b& valid, int size,
                      const SearchOptions& o) {
  SampleSet s;
  s.size = size;
  s.pitch = size == 6 ? 8 : size;  // the sizes Scorer reads SIMD-wide: 6 as 8 (kLevelPadPx >= 2)
  const int n_pix = size * size;
  const int need = static_cast<int>(std::ceil(o.min_sample_valid * n_pix));
  s.min_col = s.min_row = std::numeric_limits<int>::max();
  s.max_col_end = s.max_row_end = std::numeric_limits<int>::min();
  std::vector<float> v(static_cast<size_t>(size) * s.pitch, 0.f);
  for (int r = 0; r + size <= image.rows; r += size) {
    for (int c = 0; c + size <= image.cols; c += size) {
      int n = 0;
      double sum = 0;
      for (int i = 0; i < size; ++i)
        for (int j = 0; j < size; ++j)
          if (valid(r + i, c + j)) {
            ++n;
            sum += image(r + i, c + j);
          }
      if (n < need || n == 0) continue;
      const double mean = sum / n;
      double ss = 0;
      for (int i = 0; i < size; ++i)
        for (int j = 0; j < size; ++j) {
          const bool ok = valid(r + i, c + j) != 0;
          const double d = ok ? image(r + i, c + j) - mean : 0.0;
          v[i * s.pitch + j] = static_cast<float>(d);
          ss += d * d;
        }
      if (std::sqrt(ss / n) < o.min_sample_std) continue;  // too little texture
      s.col.push_back(c);
      s.row.push_back(r);
      s.inv_norm.push_back(static_cast<float>(1.0 / (std::sqrt(ss) * std::sqrt(double(n)))));
      s.values.insert(s.values.end(), v.begin(), v.end());
      s.min_col = std::min(s.min_col, c);
      s.min_row = std::min(s.min_row, r);
      s.max_col_end = std::max(s.max_col_end, c + size);
      s.max_row_end = std::max(s.max_row_end, r + size);
    }
  }
  return s;
}

// The shifts (in level px, relative to the mosaic's placement) for which
// every sample stays inside the orbital map, intersected with the window.
struct ShiftRange {
  int c_min = 0, c_max = -1, r_min = 0, r_max = -1;
  bool clipped = false;
  bool empty() const { return c_max < c_min || r_max < r_min; }
};

ShiftRange MakeRange(const SampleSet& s, int origin_col, int origin_row, int cols, int rows,
                     int half_c, int half_r) {
  ShiftRange g;
  const int lo_c = -origin_col - s.min_col, hi_c = cols - origin_col - s.max_col_end;
  const int lo_r = -origin_row - s.min_row, hi_r = rows - origin_row - s.max_row_end;
  g.c_min = std::max(-half_c, lo_c);
  g.c_max = std::min(half_c, hi_c);
  g.r_min = std::max(-half_r, lo_r);
  g.r_max = std::min(half_r, hi_r);
  g.clipped = g.c_min != -half_c || g.c_max != half_c || g.r_min != -half_r || g.r_max != half_r;
  return g;
}

// Sum of v[i][j] * o[i][j] over an N x N patch (v with rows P apart, zeros
// past N; o with a row stride, readable P columns wide). Per-column partial
// sums, added at the end: with the sizes known at compile time the compiler
// keeps them in SIMD registers (-O2, no -march), 3-4x fewer instructions
// than one running sum, the hot loop of every DICOR estimate. P a multiple
// of 4 (6 read as 8: 4.2 -> 1.1 instructions per product); the padding
// columns add zeros to partial sums that are left out.
template <int N, int P>
inline float Dot(const float* v, const float* o, size_t stride) {
  float col[P] = {};
  for (int i = 0; i < N; ++i, o += stride, v += P)
    for (int j = 0; j < P; ++j) col[j] += v[j] * o[j];
  float acc = 0.f;
  for (int j = 0; j < N; ++j) acc += col[j];
  return acc;
}

// Four floats, two doubles, two 64-bit masks in one SIMD register (GCC /
// Clang vector extensions: SSE2 at -O2 on x86-64, plain code elsewhere).
typedef float F4 __attribute__((vector_size(16)));
typedef double D2 __attribute__((vector_size(16)));
typedef long long M2 __attribute__((vector_size(16)));
template <typename V>
inline V LoadV(const void* p) {
  V r;
  std::memcpy(&r, p, sizeof r);
  return r;
}

// Dot<N, P> at 8 consecutive shifts along a row: lanes s of (lo, hi) =
// Dot<N, P>(v, o + s, stride), each lane the same products and sums in the
// same order (bit-identical), each sample value multiplied into 8 shifts at
// once. `vb` holds the sample's N x N values each broadcast to 4 lanes
// (row-major, no padding). The 2N per-column partial sums stay in
// registers. Reads N + 7 columns of o per row: within the N columns of the
// last shift.
template <int N>
inline void Dot8(const F4* vb, const float* o, size_t stride, F4* lo_out, F4* hi_out) {
  F4 lo[N], hi[N];
#pragma GCC unroll 8
  for (int j = 0; j < N; ++j) lo[j] = hi[j] = F4{};
  for (int i = 0; i < N; ++i, o += stride, vb += N)
#pragma GCC unroll 8
    for (int j = 0; j < N; ++j) {
      lo[j] += vb[j] * LoadV<F4>(o + j);
      hi[j] += vb[j] * LoadV<F4>(o + j + 4);
    }
  F4 a = F4{}, b = F4{};
#pragma GCC unroll 8
  for (int j = 0; j < N; ++j) {
    a += lo[j];
    b += hi[j];
  }
  *lo_out = a;
  *hi_out = b;
}

inline float DotAnySize(const float* v, const float* o, size_t stride, int size, int pitch) {
  float acc = 0.f;
  for (int i = 0; i < size; ++i, o += stride, v += pitch)
    for (int j = 0; j < size; ++j) acc += v[j] * o[j];
  return acc;
}

// Mean ZNCC of the samples at one shift; NaN when too few samples have
// orbital texture under them.
class Scorer {
 public:
  Scorer(const OrbitalReference::Level& level, const SampleSet& samples, int origin_col,
         int origin_row, double min_orbital_std, int min_count)
      : level_(level), s_(samples), oc_(origin_col), or_(origin_row),
        min_var_(min_orbital_std * min_orbital_std), min_count_(min_count) {
    if (Batchable()) {
      broadcast_.reserve(static_cast<size_t>(s_.count()) * 36);
      for (int k = 0; k < s_.count(); ++k)
        for (int i = 0; i < 6; ++i)
          for (int j = 0; j < 6; ++j) {
            const float v = s_.values[(k * 6 + i) * s_.pitch + j];
            broadcast_.push_back(F4{v, v, v, v});
          }
    }
  }

  // With `per_sample`, each sample's ZNCC (NaN where skipped) is returned too.
  float Score(int dc, int dr, int* used = nullptr, std::vector<float>* per_sample = nullptr) const {
    if (per_sample) per_sample->assign(s_.count(), kNaN);
    const int size = s_.size, n_pix = size * size;
    const double inv_n = 1.0 / n_pix;
    const size_t stride = level_.image.step1();
    const float* img = level_.image.ptr<float>(0);
    const size_t istride = level_.sum.step1();
    const double* sum = level_.sum.ptr<double>(0);
    const double* sq = level_.sqsum.ptr<double>(0);
    const bool mapped = level_.window_px == size;
    const double* var_map = mapped ? level_.window_var.ptr<double>(0) : nullptr;
    const size_t vstride = mapped ? level_.window_var.step1() : 0;
    double total = 0;
    int count = 0;
    for (int k = 0; k < s_.count(); ++k) {
      const int c = oc_ + dc + s_.col[k], r = or_ + dr + s_.row[k];
      const double var =
          mapped ? var_map[r * vstride + c] : WindowVariance(sum, sq, istride, r, c, size, inv_n);
      if (var < min_var_) continue;
      const float* v = &s_.values[static_cast<size_t>(k) * size * s_.pitch];
      const float* o = img + r * stride + c;
      const float acc = size == 8   ? Dot<8, 8>(v, o, stride)
                        : size == 6 ? Dot<6, 8>(v, o, stride)
                                    : DotAnySize(v, o, stride, size, s_.pitch);
      const double z = acc * s_.inv_norm[k] / std::sqrt(var);
      if (per_sample) (*per_sample)[k] = static_cast<float>(z);
      total += z;
      ++count;
    }
    if (used) *used = count;
    if (count < min_count_) return kNaN;
    return static_cast<float>(total / count);
  }

  // Score at the 8 shifts (dc .. dc + 7, dr) into out[0..7], exactly as 8
  // calls of Score: for 6 px samples with the variance map (the coarse
  // level of the defaults), Batchable(). Two lanes at a time in doubles,
  // each lane's sum in the order of Score; a sample skipped at a shift adds
  // +0 to a sum that is never -0.
  bool Batchable() const { return s_.size == 6 && s_.pitch == 8 && level_.window_px == 6; }
  void Score8(int dc, int dr, float* out) const {
    const size_t stride = level_.image.step1();
    const float* img = level_.image.ptr<float>(0);
    const double* var_map = level_.window_var.ptr<double>(0);
    const double* sd_map = level_.window_sd.ptr<double>(0);
    const size_t vstride = level_.window_var.step1();
    const D2 min_var = D2{} + min_var_;
    D2 total[4] = {};
    M2 count[4] = {};
    for (int k = 0; k < s_.count(); ++k) {
      const int c = oc_ + dc + s_.col[k], r = or_ + dr + s_.row[k];
      F4 lo, hi;
      Dot8<6>(&broadcast_[static_cast<size_t>(k) * 36], img + r * stride + c, stride, &lo, &hi);
      lo *= s_.inv_norm[k];  // the float products of Score
      hi *= s_.inv_norm[k];
      const D2 z[4] = {__builtin_convertvector(__builtin_shufflevector(lo, lo, 0, 1), D2),
                       __builtin_convertvector(__builtin_shufflevector(lo, lo, 2, 3), D2),
                       __builtin_convertvector(__builtin_shufflevector(hi, hi, 0, 1), D2),
                       __builtin_convertvector(__builtin_shufflevector(hi, hi, 2, 3), D2)};
      const size_t at = r * vstride + c;
#pragma GCC unroll 4
      for (int l = 0; l < 4; ++l) {
        const M2 used = ~(LoadV<D2>(var_map + at + 2 * l) < min_var);
        total[l] += (D2)((M2)(z[l] / LoadV<D2>(sd_map + at + 2 * l)) & used);
        count[l] -= used;
      }
    }
    for (int l = 0; l < 8; ++l) {
      const long long n = count[l / 2][l % 2];
      out[l] = n < min_count_ ? kNaN : static_cast<float>(total[l / 2][l % 2] / static_cast<int>(n));
    }
  }

 private:
  const OrbitalReference::Level& level_;
  const SampleSet& s_;
  int oc_, or_;
  double min_var_;
  int min_count_;
  std::vector<F4> broadcast_;  // Batchable(): each sample value in 4 lanes, 36 per sample
};

int MinCount(const SearchOptions& o, const SampleSet& s) {
  return std::max(o.min_samples, static_cast<int>(std::ceil(o.min_sample_fraction * s.count())));
}

// The coarse score of every shift of `cr` (NaN: too few samples scored).
cv::Mat1f ScoreCoarse(const SearchOptions& so, const OrbitalReference& orb, const SampleSet& coarse,
                      const ShiftRange& cr, int ccol0, int crow0) {
  const Scorer coarse_scorer(orb.coarse(), coarse, ccol0, crow0, so.min_orbital_std,
                             MinCount(so, coarse));
  const int nc = cr.c_max - cr.c_min + 1, nr = cr.r_max - cr.r_min + 1;
  cv::Mat1f cmap(nr, nc, kNaN);
  const bool batch = coarse_scorer.Batchable();
  for (int r = 0; r < nr; ++r) {
    int c = 0;
    if (batch && nc >= 8) {
      for (; c + 8 <= nc; c += 8) coarse_scorer.Score8(cr.c_min + c, cr.r_min + r, &cmap(r, c));
      // Two or more last shifts as the 8 that end the row (those already
      // scored are written again with the same values); one is cheaper
      // alone (callgrind: bench and campaign runs, thresholds 1, 2, 4).
      if (nc - c >= 2) {
        coarse_scorer.Score8(cr.c_min + nc - 8, cr.r_min + r, &cmap(r, nc - 8));
        c = nc;
      }
    }
    for (; c < nc; ++c) cmap(r, c) = coarse_scorer.Score(cr.c_min + c, cr.r_min + r);
  }
  return cmap;
}

int CountFinite(const cv::Mat1f& m) {
  int n = 0;
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) n += std::isfinite(m(r, c));
  return n;
}

float MedianOfFinite(const cv::Mat1f& m) {
  std::vector<float> vals;
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c)
      if (std::isfinite(m(r, c))) vals.push_back(m(r, c));
  if (vals.empty()) return kNaN;
  std::nth_element(vals.begin(), vals.begin() + vals.size() / 2, vals.end());
  return vals[vals.size() / 2];
}

}  // namespace

OrbitalReference::OrbitalReference(const cv::Mat1f& preprocessed, const Georef& georef,
                                   int coarse_factor, int coarse_sample_px)
    : georef_(georef) {
  georef.Validate("OrbitalReference");
  if (preprocessed.rows != georef.height || preprocessed.cols != georef.width)
    throw Error("OrbitalReference: image is " + std::to_string(preprocessed.cols) + "x" +
                std::to_string(preprocessed.rows) + ", georef says " +
                std::to_string(georef.width) + "x" + std::to_string(georef.height));
  if (coarse_factor < 1) throw Error("OrbitalReference: coarse_factor must be >= 1");
  fine_ = MakeLevel(preprocessed.clone(), 1, georef.resolution_m);
  const int f = coarse_factor;
  cv::Mat1f coarse;
  cv::resize(preprocessed(cv::Rect(0, 0, georef.width / f * f, georef.height / f * f)), coarse,
             cv::Size(georef.width / f, georef.height / f), 0, 0, cv::INTER_AREA);
  coarse_ = MakeLevel(coarse, f, georef.resolution_m * f, coarse_sample_px);
}

std::string SearchOptions::Check() const {
  if (coarse_factor < 1 || coarse_factor > 8) return "search.coarse_factor must be in [1, 8]";
  if (sample_px < 2) return "search.sample_px must be >= 2";
  if (coarse_sample_px < 2) return "search.coarse_sample_px must be >= 2";
  if (!(min_sample_valid > 0 && min_sample_valid <= 1))
    return "search.min_sample_valid must be in (0, 1]";
  if (!(min_sample_std >= 0) || !(min_orbital_std >= 0))
    return "search.min_sample_std and min_orbital_std must be >= 0";
  if (min_samples < 1) return "search.min_samples must be >= 1";
  if (min_mosaic_samples < 0) return "search.min_mosaic_samples must be >= 0";
  if (!(min_sample_fraction >= 0 && min_sample_fraction <= 1))
    return "search.min_sample_fraction must be in [0, 1]";
  if (num_candidates < 1) return "search.num_candidates must be >= 1";
  if (!(candidate_separation_m >= 0)) return "search.candidate_separation_m must be >= 0";
  if (refine_radius_px < 1) return "search.refine_radius_px must be >= 1";
  return "";
}

std::string AnalysisOptions::Check() const {
  if (!(min_distinctness >= 0 && min_distinctness <= 1))
    return "analysis.min_distinctness must be in [0, 1]";
  if (!(lobe_level > 0 && lobe_level < 1)) return "analysis.lobe_level must be in (0, 1)";
  if (!(min_margin_t >= 0)) return "analysis.min_margin_t must be >= 0";
  if (!(max_lobe_area_m2 > 0)) return "analysis.max_lobe_area_m2 must be > 0";
  if (!(max_sigma_m > 0)) return "analysis.max_sigma_m must be > 0";
  if (!(covariance_scale > 0)) return "analysis.covariance_scale must be > 0";
  if (!(lobe_covariance_scale >= 0)) return "analysis.lobe_covariance_scale must be >= 0";
  if (!(min_sigma_m >= 0)) return "analysis.min_sigma_m must be >= 0";
  return "";
}

CoarseMosaic MakeCoarseMosaic(const Mosaic& mosaic, int factor) {
  if (factor < 1) throw Error("MakeCoarseMosaic: factor must be >= 1");
  if (mosaic.col0 % factor != 0 || mosaic.row0 % factor != 0)
    throw Error("MakeCoarseMosaic: the mosaic is not aligned on the coarse grid");
  CoarseMosaic c;
  c.col0 = mosaic.col0 / factor;
  c.row0 = mosaic.row0 / factor;
  if (!mosaic.image.empty()) Downsample(mosaic.image, mosaic.valid, factor, &c.image, &c.valid);
  return c;
}

CoarseMosaic TurnCoarseMosaic(const CoarseMosaic& m, const OrbitalReference& orb,
                              const Eigen::Vector2d& center, double yaw) {
  CoarseMosaic t;
  if (m.image.empty()) return t;
  const Georef& g = orb.georef();
  const double res = g.resolution_m * orb.coarse_factor();
  // Coarse pixel (c, r) -> turned (sign +1) or turned back (-1) -> coarse
  // pixel; pixel centres are at x0 + (c + 0.5) res, y0 - (r + 0.5) res.
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  auto map = [&](double c, double r, double sign, double* oc, double* orow) {
    const double dx = g.x0 + (c + 0.5) * res - center.x(), dy = g.y0 - (r + 0.5) * res - center.y();
    const double x = center.x() + cy * dx - sign * sy * dy, y = center.y() + sign * sy * dx + cy * dy;
    *oc = (x - g.x0) / res - 0.5;
    *orow = (g.y0 - y) / res - 0.5;
  };
  double cmin = 1e30, cmax = -1e30, rmin = 1e30, rmax = -1e30;
  for (int k = 0; k < 4; ++k) {
    double pc, pr;
    map(m.col0 + ((k & 1) ? m.image.cols - 0.5 : -0.5), m.row0 + ((k & 2) ? m.image.rows - 0.5 : -0.5),
        1, &pc, &pr);
    cmin = std::min(cmin, pc);
    cmax = std::max(cmax, pc);
    rmin = std::min(rmin, pr);
    rmax = std::max(rmax, pr);
  }
  t.col0 = static_cast<int>(std::floor(cmin));
  t.row0 = static_cast<int>(std::floor(rmin));
  const int w = static_cast<int>(std::ceil(cmax)) - t.col0 + 1;
  const int h = static_cast<int>(std::ceil(rmax)) - t.row0 + 1;
  t.image = cv::Mat1f(h, w, 0.f);
  t.valid = cv::Mat1b(h, w, uchar(0));
  // Output pixel -> source pixel is affine: q = q00 + c dcol + r drow.
  double q0c, q0r, q1c, q1r, q2c, q2r;
  map(t.col0, t.row0, -1, &q0c, &q0r);
  map(t.col0 + 1, t.row0, -1, &q1c, &q1r);
  map(t.col0, t.row0 + 1, -1, &q2c, &q2r);
  const double dcc = q1c - q0c, dcr = q1r - q0r, drc = q2c - q0c, drr = q2r - q0r;
  q0c -= m.col0;
  q0r -= m.row0;
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const double qx = q0c + c * dcc + r * drc, qy = q0r + c * dcr + r * drr;
      if (!(qx >= -1 && qy >= -1 && qx < m.image.cols && qy < m.image.rows)) continue;
      if (SampleValid(m.image, m.valid, qx, qy, &t.image(r, c))) t.valid(r, c) = 255;
    }
  return t;
}

bool ScreenMosaic(const SearchOptions& so, const OrbitalReference& orb, const CoarseMosaic& m,
                  double window_x_m, double window_y_m, CoarseScreen* out) {
  if (out == nullptr) throw Error("ScreenMosaic: screen must not be null");
  if (so.coarse_factor != orb.coarse_factor())
    throw Error("ScreenMosaic: the orbital reference was built with coarse factor " +
                std::to_string(orb.coarse_factor()) + ", options say " +
                std::to_string(so.coarse_factor));
  *out = CoarseScreen();
  if (m.image.empty()) {
    out->reason = "the mosaic has no valid pixel";
    return false;
  }
  const SampleSet coarse = MakeSamples(m.image, m.valid, so.coarse_sample_px, so);
  out->samples = coarse.count();
  if (coarse.count() < so.min_samples) {
    out->reason = "too few textured coarse samples in the mosaic: " + std::to_string(coarse.count()) +
                  " (need " + std::to_string(so.min_samples) + ")";
    return false;
  }
  // The coarse shifts of MatchMosaic's window.
  const int f = so.coarse_factor;
  const double res = orb.georef().resolution_m, cres = res * f;
  const int half_c = static_cast<int>(std::ceil(window_x_m / res - 1e-9));
  const int half_r = static_cast<int>(std::ceil(window_y_m / res - 1e-9));
  const ShiftRange cr = MakeRange(coarse, m.col0, m.row0, orb.coarse().image.cols,
                                  orb.coarse().image.rows, (half_c + f - 1) / f, (half_r + f - 1) / f);
  if (cr.empty()) {
    out->reason = Fmt("the search window (+-%.1f m x +-%.1f m) leaves the orbital map", window_x_m,
                      window_y_m);
    return false;
  }
  const cv::Mat1f cmap = ScoreCoarse(so, orb, coarse, cr, m.col0, m.row0);
  out->shifts = cmap.rows * cmap.cols;
  float best = -std::numeric_limits<float>::infinity();
  for (int r = 0; r < cmap.rows; ++r)
    for (int c = 0; c < cmap.cols; ++c)
      if (cmap(r, c) > best) {
        best = cmap(r, c);
        out->shift_m = {(cr.c_min + c) * cres, -(cr.r_min + r) * cres};
      }
  if (!std::isfinite(best)) {
    out->reason = "the orbital orthoimage is textureless over the search window";
    return false;
  }
  out->peak = best;
  out->median = MedianOfFinite(cmap);
  out->found = true;
  return true;
}

namespace {

// A shift's score on a map: coarse cells or fine pixels.
struct Cell {
  float score;
  int c, r;
};

// The local maxima of the coarse map (8-neighbourhood, ties kept), best
// first.
std::vector<Cell> CoarseMaxima(const cv::Mat1f& cmap) {
  const int nc = cmap.cols, nr = cmap.rows;
  std::vector<Cell> maxima;
  for (int r = 0; r < nr; ++r)
    for (int c = 0; c < nc; ++c) {
      const float v = cmap(r, c);
      if (!std::isfinite(v)) continue;
      bool is_max = true;
      for (int i = -1; i <= 1 && is_max; ++i)
        for (int j = -1; j <= 1; ++j) {
          if ((i || j) && r + i >= 0 && r + i < nr && c + j >= 0 && c + j < nc && cmap(r + i, c + j) > v) {
            is_max = false;
            break;
          }
        }
      if (is_max) maxima.push_back({v, c, r});
    }
  std::sort(maxima.begin(), maxima.end(), [](const Cell& a, const Cell& b) { return a.score > b.score; });
  return maxima;
}

// The first `count` maxima at least `separation` cells from every one kept.
std::vector<Cell> SeparatedCandidates(const std::vector<Cell>& maxima, double separation, int count) {
  std::vector<Cell> candidates;
  for (const Cell& m : maxima) {
    bool far = true;
    for (const Cell& k : candidates)
      if (std::hypot(m.c - k.c, m.r - k.r) < separation) far = false;
    if (far) candidates.push_back(m);
    if (static_cast<int>(candidates.size()) >= count) break;
  }
  return candidates;
}

// The full-resolution scores over the shift range, each computed once,
// when first asked (NaN outside the range or where no score exists).
class FineMap {
 public:
  FineMap(const Scorer& scorer, const ShiftRange& range, int* computed)
      : scorer_(scorer), fr_(range), computed_(computed),
        map_(range.r_max - range.r_min + 1, range.c_max - range.c_min + 1, kNaN),
        done_(range.r_max - range.r_min + 1, range.c_max - range.c_min + 1, uchar(0)) {}
  float operator()(int dc, int dr) {
    if (dc < fr_.c_min || dc > fr_.c_max || dr < fr_.r_min || dr > fr_.r_max) return kNaN;
    const int i = dr - fr_.r_min, j = dc - fr_.c_min;
    if (!done_(i, j)) {
      map_(i, j) = scorer_.Score(dc, dr);
      done_(i, j) = 1;
      ++*computed_;
    }
    return map_(i, j);
  }

 private:
  const Scorer& scorer_;
  const ShiftRange& fr_;
  int* computed_;
  cv::Mat1f map_;
  cv::Mat1b done_;
};

// Each candidate's full-resolution optimum (fine px): the best shift within
// `radius` of its coarse cell, then a hill climb to a local maximum.
std::vector<Cell> RefineCandidates(const std::vector<Cell>& candidates, const ShiftRange& cr, int f, int radius,
                                   FineMap& fine_at) {
  std::vector<Cell> refined;
  for (const Cell& k : candidates) {
    const int cc = (cr.c_min + k.c) * f, rc = (cr.r_min + k.r) * f;
    float cb = -std::numeric_limits<float>::infinity();
    int bc = cc, br = rc;
    for (int dr = rc - radius; dr <= rc + radius; ++dr)
      for (int dc = cc - radius; dc <= cc + radius; ++dc) {
        const float v = fine_at(dc, dr);
        if (v > cb) {
          cb = v;
          bc = dc;
          br = dr;
        }
      }
    if (!std::isfinite(cb)) continue;
    for (int it = 0; it < 64; ++it) {  // climb until a local maximum
      int nc2 = bc, nr2 = br;
      for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j) {
          const float v = fine_at(bc + j, br + i);
          if (v > cb) {
            cb = v;
            nc2 = bc + j;
            nr2 = br + i;
          }
        }
      if (nc2 == bc && nr2 == br) break;
      bc = nc2;
      br = nr2;
    }
    refined.push_back({cb, bc, br});
  }
  return refined;
}

// Sub-pixel refinement of the best shift: a Newton step on the 3x3
// quadratic fit of `s(j, i)`, the score j columns and i rows from it, each
// axis clamped to half a pixel; the quadratic's value there in
// *interpolated.
template <typename S>
Eigen::Vector2d SubPixel(S s, double s0, double* interpolated) {
  const double sxm = s(-1, 0), sxp = s(1, 0), sym = s(0, -1), syp = s(0, 1);
  double hcc = sxp - 2 * s0 + sxm, hrr = syp - 2 * s0 + sym;
  double hcr = 0.25 * (s(1, 1) - s(1, -1) - s(-1, 1) + s(-1, -1));
  double gc = 0.5 * (sxp - sxm), gr = 0.5 * (syp - sym);
  double sub_c = 0, sub_r = 0;
  const bool have_c = std::isfinite(hcc) && hcc < 0, have_r = std::isfinite(hrr) && hrr < 0;
  if (!std::isfinite(hcr)) hcr = 0;
  Eigen::Matrix2d hpx;
  hpx << hcc, hcr, hcr, hrr;
  if (have_c && have_r && hpx.determinant() > 0) {
    const Eigen::Vector2d d = -hpx.inverse() * Eigen::Vector2d(gc, gr);
    sub_c = d.x();
    sub_r = d.y();
  } else {
    if (have_c) sub_c = -gc / hcc;
    if (have_r) sub_r = -gr / hrr;
  }
  sub_c = std::clamp(sub_c, -0.5, 0.5);
  sub_r = std::clamp(sub_r, -0.5, 0.5);
  *interpolated = s0 + gc * sub_c + gr * sub_r +
                  0.5 * ((have_c ? hcc : 0) * sub_c * sub_c + (have_r ? hrr : 0) * sub_r * sub_r) +
                  (have_c && have_r ? hcr * sub_c * sub_r : 0);
  return {sub_c, sub_r};
}

// The coarse map's main lobe around the winner (best_c, best_r, fine px):
// its area, second moments and elongation, and the best coarse maximum
// outside it, into `an` (whose median is set).
void AnalyseLobe(const cv::Mat1f& cmap, const std::vector<Cell>& maxima, const ShiftRange& cr, int f, double res,
                 int best_c, int best_r, const AnalysisOptions& ao, ScoreAnalysis* an) {
  const int nc = cmap.cols, nr = cmap.rows;
  // The winner's coarse cell: the best of the cells around best / f.
  const int wc = static_cast<int>(std::floor(double(best_c) / f + 0.5)) - cr.c_min;
  const int wr = static_cast<int>(std::floor(double(best_r) / f + 0.5)) - cr.r_min;
  int pc = -1, pr = -1;
  float pv = -std::numeric_limits<float>::infinity();
  for (int i = -1; i <= 1; ++i)
    for (int j = -1; j <= 1; ++j) {
      const int r = wr + i, c = wc + j;
      if (r >= 0 && r < nr && c >= 0 && c < nc && cmap(r, c) > pv) {
        pv = cmap(r, c);
        pc = c;
        pr = r;
      }
    }
  if (pc < 0) return;
  cv::Mat1b lobe(nr, nc, uchar(0));
  an->coarse_peak = pv;
  const float level = static_cast<float>(an->median + ao.lobe_level * (pv - an->median));
  std::vector<std::pair<int, int>> stack{{pr, pc}};
  lobe(pr, pc) = 1;
  double n = 0, mc = 0, mr = 0, mcc = 0, mrr = 0, mcr = 0;
  while (!stack.empty()) {
    const auto [r, c] = stack.back();
    stack.pop_back();
    n += 1;
    mc += c;
    mr += r;
    mcc += double(c) * c;
    mrr += double(r) * r;
    mcr += double(c) * r;
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j) {
        const int rr = r + i, cc = c + j;
        if (rr < 0 || rr >= nr || cc < 0 || cc >= nc || lobe(rr, cc)) continue;
        if (cmap(rr, cc) >= level) {
          lobe(rr, cc) = 1;
          stack.push_back({rr, cc});
        }
      }
  }
  const double cell = res * f;
  an->lobe_area_m2 = n * cell * cell;
  mc /= n;
  mr /= n;
  Eigen::Matrix2d m2;
  m2 << mcc / n - mc * mc + 1.0 / 12, mcr / n - mc * mr, mcr / n - mc * mr, mrr / n - mr * mr + 1.0 / 12;
  // In world metres (x = col, y = -row).
  an->lobe_moments << m2(0, 0), -m2(0, 1), -m2(1, 0), m2(1, 1);
  an->lobe_moments *= cell * cell;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(m2);
  an->lobe_elongation =
      std::sqrt(std::max(es.eigenvalues()(1), 1e-12) / std::max(es.eigenvalues()(0), 1e-12));
  // Second peak on the coarse map: best local maximum outside the main lobe
  // (dilated by a cell). Reported; the low frequencies that dominate the
  // coarse level make it a noisy measure of ambiguity.
  cv::Mat1b grown;
  cv::dilate(lobe, grown, cv::Mat());
  an->coarse_second_peak = an->median;
  for (const Cell& m : maxima)
    if (!grown(m.r, m.c)) {
      an->coarse_second_peak = m.score;
      break;
    }
}

// Second peak at full resolution: the best other refined candidate away
// from the winner; distinctness compares it with the winner, relative to
// the background (the coarse map's median); and the margin over it, sample
// by sample: paired t statistic of the per-sample ZNCC differences (winner
// - runner-up) over the samples scored at both, large when most samples
// prefer the winner, whatever the level of the scores.
void AnalyseRunnerUp(const std::vector<Cell>& refined, const Scorer& fine_scorer, double res, int best_c, int best_r,
                     float best, double separation_m, ScoreAnalysis* an) {
  an->second_peak = an->median;
  for (const Cell& k : refined) {
    const double d = std::hypot(k.c - best_c, k.r - best_r) * res;
    if (d > separation_m && k.score > an->second_peak) {
      an->second_peak = k.score;
      an->second_offset_m = {(k.c - best_c) * res, -(k.r - best_r) * res};
    }
  }
  const double prominence = best - an->median;
  an->distinctness = prominence > 0 ? (best - an->second_peak) / prominence : 0.0;
  an->margin_t = std::numeric_limits<double>::infinity();
  if (an->second_offset_m.norm() > 0) {
    std::vector<float> zw, zs;
    fine_scorer.Score(best_c, best_r, nullptr, &zw);
    fine_scorer.Score(best_c + static_cast<int>(std::lround(an->second_offset_m.x() / res)),
                      best_r - static_cast<int>(std::lround(an->second_offset_m.y() / res)), nullptr, &zs);
    double sd = 0, sdd = 0;
    int n = 0;
    for (size_t k = 0; k < zw.size(); ++k)
      if (std::isfinite(zw[k]) && std::isfinite(zs[k])) {
        const double d = zw[k] - zs[k];
        sd += d;
        sdd += d * d;
        ++n;
      }
    if (n >= 2) {
      const double mean = sd / n, var = std::max((sdd - n * mean * mean) / (n - 1), 1e-12);
      an->margin_t = mean / std::sqrt(var / n);
    } else {
      an->margin_t = 0;
    }
  }
}

// Covariance from the peak's shape (docs/dicor.md): the curvature A of a
// quadratic fit of the fine scores `s(j, i)` over +-2 px, Cov = scale (1 -
// s) / (s n) A^-1 with n the samples, plus a share of the main lobe's
// second moments (which see a ridge the fit may miss), plus a floor.
template <typename S>
void PeakCovariance(S s, double res, float best, int samples, const AnalysisOptions& ao, ScoreAnalysis* an) {
  Eigen::Matrix<double, 6, 6> ntn = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> nts = Eigen::Matrix<double, 6, 1>::Zero();
  int fit_points = 0;
  for (int i = -2; i <= 2; ++i)
    for (int j = -2; j <= 2; ++j) {
      const double v = s(j, i);
      if (!std::isfinite(v)) continue;
      const double x = j * res, y = -i * res;  // metres, world axes
      Eigen::Matrix<double, 6, 1> phi;
      phi << 1, x, y, x * x, x * y, y * y;
      ntn += phi * phi.transpose();
      nts += phi * v;
      ++fit_points;
    }
  // Per principal direction of the fit: a direction without curvature (a
  // ridge, a saddle) gets an unbounded variance, a curved one k / lambda.
  constexpr double kUnbounded = 1e4;  // m^2
  an->covariance = kUnbounded * Eigen::Matrix2d::Identity();
  if (fit_points >= 12 && best > 0 && best < 1) {
    const Eigen::Matrix<double, 6, 1> q = ntn.ldlt().solve(nts);
    Eigen::Matrix2d a_m;  // -Hessian of the score, per m^2
    a_m << -2 * q(3), -q(4), -q(4), -2 * q(5);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> ea(a_m);
    const double k = ao.covariance_scale * (1.0 - best) / (best * samples);
    Eigen::Vector2d var;
    for (int i = 0; i < 2; ++i) {
      const double lambda = ea.eigenvalues()(i);
      var(i) = lambda > k / kUnbounded ? k / lambda : kUnbounded;
    }
    an->covariance = ea.eigenvectors() * var.asDiagonal() * ea.eigenvectors().transpose();
  }
  an->covariance +=
      ao.lobe_covariance_scale * an->lobe_moments + ao.min_sigma_m * ao.min_sigma_m * Eigen::Matrix2d::Identity();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> ec(an->covariance);
  an->max_sigma_m = std::sqrt(std::max(ec.eigenvalues()(1), 0.0));
}

// Why the analysed optimum is refused, or "".
std::string RejectReason(const ScoreAnalysis& an, const AnalysisOptions& ao) {
  if (an.peak_score < ao.min_peak_score)
    return Fmt("weak optimum: mean ZNCC %.3f < %.3f", an.peak_score, ao.min_peak_score);
  if (an.at_border) return "optimum on the border of the search window";
  if (an.margin_t < ao.min_margin_t)
    return Fmt("ambiguous optimum: a second peak %.1f m away scores %.3f against %.3f "
               "(margin t %.1f < %.1f)",
               an.second_offset_m.norm(), an.second_peak, an.peak_score, an.margin_t, ao.min_margin_t);
  if (an.distinctness < ao.min_distinctness)
    return Fmt("ambiguous optimum: a second peak %.1f m away scores %.3f against %.3f "
               "(distinctness %.2f)",
               an.second_offset_m.norm(), an.second_peak, an.peak_score, an.distinctness);
  if (an.lobe_area_m2 > ao.max_lobe_area_m2)
    return Fmt("spread optimum: near-optimal region %.1f m^2 > %.1f m^2", an.lobe_area_m2, ao.max_lobe_area_m2);
  if (an.max_sigma_m > ao.max_sigma_m)
    return Fmt("uncertain optimum: largest std %.2f m > %.2f m", an.max_sigma_m, ao.max_sigma_m);
  return "";
}

}  // namespace

bool MatchMosaic(const SearchOptions& so, const AnalysisOptions& ao, const OrbitalReference& orb,
                 const Mosaic& mosaic, double window_x_m, double window_y_m, MatchReport* rep) {
  if (rep == nullptr) throw Error("MatchMosaic: report must not be null");
  if (const std::string e = so.Check(); !e.empty()) throw Error("MatchMosaic: " + e);
  if (const std::string e = ao.Check(); !e.empty()) throw Error("MatchMosaic: " + e);
  if (so.coarse_factor != orb.coarse_factor())
    throw Error("MatchMosaic: the orbital reference was built with coarse factor " +
                std::to_string(orb.coarse_factor()) + ", options say " +
                std::to_string(so.coarse_factor));
  *rep = MatchReport();
  rep->window_x_m = window_x_m;
  rep->window_y_m = window_y_m;
  if (mosaic.empty()) {
    rep->reason = "the mosaic has no valid pixel";
    return false;
  }
  const int f = so.coarse_factor;
  if (mosaic.col0 % f != 0 || mosaic.row0 % f != 0 || mosaic.image.cols % f != 0 ||
      mosaic.image.rows % f != 0)
    throw Error("MatchMosaic: the mosaic is not aligned on the coarse grid");
  const double res = orb.georef().resolution_m;
  if (std::abs(mosaic.georef.resolution_m - res) > 1e-9)
    throw Error("MatchMosaic: mosaic and orbital resolutions differ");
  const auto t0 = std::chrono::steady_clock::now();

  // --- samples of both levels
  const SampleSet fine = MakeSamples(mosaic.image, mosaic.valid, so.sample_px, so);
  cv::Mat1f cimg;
  cv::Mat1b cvalid;
  Downsample(mosaic.image, mosaic.valid, f, &cimg, &cvalid);
  const SampleSet coarse = MakeSamples(cimg, cvalid, so.coarse_sample_px, so);
  rep->fine_samples = fine.count();
  rep->coarse_samples = coarse.count();
  if (fine.count() < std::max(so.min_samples, so.min_mosaic_samples) ||
      coarse.count() < so.min_samples) {
    rep->reason = "too few textured samples in the mosaic: " + std::to_string(fine.count()) +
                  " (need " + std::to_string(std::max(so.min_samples, so.min_mosaic_samples)) +
                  "), " + std::to_string(coarse.count()) + " coarse (need " +
                  std::to_string(so.min_samples) + "); " + std::to_string(mosaic.valid_count) +
                  " valid px";
    return false;
  }

  // --- coarse grid search over the whole window
  const int half_c = static_cast<int>(std::ceil(window_x_m / res - 1e-9));
  const int half_r = static_cast<int>(std::ceil(window_y_m / res - 1e-9));
  const int ccol0 = mosaic.col0 / f, crow0 = mosaic.row0 / f;
  const ShiftRange cr = MakeRange(coarse, ccol0, crow0, orb.coarse().image.cols,
                                  orb.coarse().image.rows, (half_c + f - 1) / f, (half_r + f - 1) / f);
  const ShiftRange fr = MakeRange(fine, mosaic.col0, mosaic.row0, orb.fine().image.cols,
                                  orb.fine().image.rows, half_c, half_r);
  rep->window_clipped = cr.clipped || fr.clipped;
  if (cr.empty() || fr.empty()) {
    rep->reason = Fmt("the search window (+-%.1f m x +-%.1f m) leaves the orbital map", window_x_m,
                      window_y_m);
    return false;
  }
  const cv::Mat1f cmap = ScoreCoarse(so, orb, coarse, cr, ccol0, crow0);
  rep->coarse_shifts = cmap.rows * cmap.cols;
  rep->coarse_map = cmap;
  rep->coarse_map_origin = {cr.c_min, cr.r_min};
  rep->coarse_s = Seconds(t0);
  if (CountFinite(cmap) == 0) {
    rep->reason = "the orbital orthoimage is textureless over the search window";
    return false;
  }

  // --- candidates: coarse local maxima, best first, kept apart; each
  // refined at full resolution
  const auto t1 = std::chrono::steady_clock::now();
  const std::vector<Cell> maxima = CoarseMaxima(cmap);
  const std::vector<Cell> candidates =
      SeparatedCandidates(maxima, so.candidate_separation_m / (res * f), so.num_candidates);
  const Scorer fine_scorer(orb.fine(), fine, mosaic.col0, mosaic.row0, so.min_orbital_std,
                           MinCount(so, fine));
  FineMap fine_at(fine_scorer, fr, &rep->fine_shifts);
  const std::vector<Cell> refined = RefineCandidates(candidates, cr, f, so.refine_radius_px + f / 2, fine_at);
  float best = -std::numeric_limits<float>::infinity();
  int best_c = 0, best_r = 0;
  for (const Cell& k : refined)
    if (k.score > best) {
      best = k.score;
      best_c = k.c;
      best_r = k.r;
    }
  if (!std::isfinite(best)) {
    rep->reason = "no full-resolution score around the coarse candidates (orbital texture)";
    return false;
  }
  auto s = [&](int j, int i) { return static_cast<double>(fine_at(best_c + j, best_r + i)); };
  double interpolated = 0;
  const Eigen::Vector2d sub = SubPixel(s, best, &interpolated);
  rep->found = true;
  rep->shift_m = {(best_c + sub.x()) * res, -(best_r + sub.y()) * res};
  rep->refine_s = Seconds(t1);

  // --- score-map analysis
  const auto t2 = std::chrono::steady_clock::now();
  ScoreAnalysis& an = rep->analysis;
  an.peak_score = best;
  an.interpolated_peak = std::max<double>(best, interpolated);
  an.at_border = best_c <= fr.c_min || best_c >= fr.c_max || best_r <= fr.r_min ||
                 best_r >= fr.r_max;
  an.median = MedianOfFinite(cmap);
  AnalyseLobe(cmap, maxima, cr, f, res, best_c, best_r, ao, &an);
  AnalyseRunnerUp(refined, fine_scorer, res, best_c, best_r, best, so.candidate_separation_m, &an);
  PeakCovariance(s, res, best, fine.count(), ao, &an);
  an.reject_reason = RejectReason(an, ao);
  rep->analysis_s = Seconds(t2);
  return true;
}

}  // namespace alper::dicor
