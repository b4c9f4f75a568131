#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

namespace alper {

// The q-quantile of `v` by nearest rank (index round(q (n - 1)) of the
// sorted values; q = 0.5 gives the upper middle of an even count); NaN when
// `v` is empty. O(n): a partial sort of the copy.
inline double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

}  // namespace alper
