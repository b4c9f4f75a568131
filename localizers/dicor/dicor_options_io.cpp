#include "alper/localizers/dicor/dicor_options_io.h"

#include <functional>
#include <map>

#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::dicor {
namespace {

// Binds JSON keys to members, in both directions.
class Binder {
 public:
  Binder(const std::string& path) : path_(path) {}
  template <typename T>
  void Bind(const std::string& key, T* member) {
    readers_[key] = [this, key, member](const nlohmann::json& j, const std::string& source) {
      *member = JsonGet<T>(j, key, source + ": " + path_);
    };
    writers_.push_back([key, member](nlohmann::json& j) { j[key] = *member; });
  }
  void Read(const nlohmann::json& j, const std::string& source) const {
    if (!j.is_object()) throw Error(source + ": " + path_ + " must be an object");
    for (const auto& [key, value] : j.items()) {
      const auto it = readers_.find(key);
      if (it == readers_.end()) {
        std::string known;
        for (const auto& [k, r] : readers_) known += (known.empty() ? "" : ", ") + k;
        throw Error(source + ": unknown key '" + path_ + key + "' (known: " + known + ")");
      }
      it->second(j, source);
    }
  }
  nlohmann::json Write() const {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& w : writers_) w(j);
    return j;
  }

 private:
  std::string path_;
  std::map<std::string, std::function<void(const nlohmann::json&, const std::string&)>> readers_;
  std::vector<std::function<void(nlohmann::json&)>> writers_;
};

// The binders of every section, on `o`.
struct Binders {
  Binder top{""}, ortho{"ortho."}, pre{"preprocess."}, buf{"buffer."}, search{"search."}, analysis{"analysis."};
  explicit Binders(DicorOptions& o) {
    ortho.Bind("flat_ground_fallback", &o.ortho.flat_ground_fallback);
    ortho.Bind("min_plane_cells", &o.ortho.min_plane_cells);
    ortho.Bind("plane_outlier_m", &o.ortho.plane_outlier_m);
    ortho.Bind("max_plane_rms_m", &o.ortho.max_plane_rms_m);
    ortho.Bind("threads", &o.ortho.threads);
    ortho.Bind("progress", &o.ortho.progress);
    pre.Bind("method", &o.preprocess.method);
    pre.Bind("window_sigma_m", &o.preprocess.window_sigma_m);
    pre.Bind("contrast_floor", &o.preprocess.contrast_floor);
    pre.Bind("noise_floor", &o.preprocess.noise_floor);
    pre.Bind("clip", &o.preprocess.clip);
    pre.Bind("smooth_m", &o.preprocess.smooth_m);
    buf.Bind("min_footprint_shift_m", &o.buffer.min_footprint_shift_m);
    buf.Bind("max_driven_m", &o.buffer.max_driven_m);
    buf.Bind("max_distance_m", &o.buffer.max_distance_m);
    buf.Bind("max_entries", &o.buffer.max_entries);
    buf.Bind("min_entries", &o.buffer.min_entries);
    search.Bind("coarse_factor", &o.search.coarse_factor);
    search.Bind("sample_px", &o.search.sample_px);
    search.Bind("coarse_sample_px", &o.search.coarse_sample_px);
    search.Bind("min_sample_valid", &o.search.min_sample_valid);
    search.Bind("min_sample_std", &o.search.min_sample_std);
    search.Bind("min_orbital_std", &o.search.min_orbital_std);
    search.Bind("min_samples", &o.search.min_samples);
    search.Bind("min_mosaic_samples", &o.search.min_mosaic_samples);
    search.Bind("min_sample_fraction", &o.search.min_sample_fraction);
    search.Bind("num_candidates", &o.search.num_candidates);
    search.Bind("candidate_separation_m", &o.search.candidate_separation_m);
    search.Bind("refine_radius_px", &o.search.refine_radius_px);
    analysis.Bind("min_peak_score", &o.analysis.min_peak_score);
    analysis.Bind("min_distinctness", &o.analysis.min_distinctness);
    analysis.Bind("min_margin_t", &o.analysis.min_margin_t);
    analysis.Bind("lobe_level", &o.analysis.lobe_level);
    analysis.Bind("max_lobe_area_m2", &o.analysis.max_lobe_area_m2);
    analysis.Bind("max_sigma_m", &o.analysis.max_sigma_m);
    analysis.Bind("covariance_scale", &o.analysis.covariance_scale);
    analysis.Bind("lobe_covariance_scale", &o.analysis.lobe_covariance_scale);
    analysis.Bind("min_sigma_m", &o.analysis.min_sigma_m);
    top.Bind("window_sigmas", &o.window_sigmas);
    top.Bind("window_margin_m", &o.window_margin_m);
    top.Bind("min_window_m", &o.min_window_m);
    top.Bind("max_window_m", &o.max_window_m);
    top.Bind("max_heading_sigma_deg", &o.max_heading_sigma_deg);
    top.Bind("yaw_search_sigmas", &o.yaw_search_sigmas);
    top.Bind("yaw_step_deg", &o.yaw_step_deg);
    top.Bind("max_yaw_search_deg", &o.max_yaw_search_deg);
    top.Bind("min_yaw_distinctness", &o.min_yaw_distinctness);
    top.Bind("yaw_refine_step_deg", &o.yaw_refine_step_deg);
    top.Bind("yaw_refine_window_m", &o.yaw_refine_window_m);
    top.Bind("yaw_sigma_floor_deg", &o.yaw_sigma_floor_deg);
    top.Bind("yaw_distortion_scale", &o.yaw_distortion_scale);
    top.Bind("reject_uncertain", &o.reject_uncertain);
    top.Bind("confirmations", &o.confirmations);
    top.Bind("confirm_tolerance_m", &o.confirm_tolerance_m);
    top.Bind("local_noise_dn", &o.local_noise_dn);
  }
};

// "ortho": its own keys, and "stereo" read by the stereo module.
void ReadOrtho(const nlohmann::json& j, const std::string& source, OrthoSourceOptions* o) {
  if (!j.is_object()) throw Error(source + ": ortho must be an object");
  DicorOptions tmp;
  tmp.ortho = *o;
  Binders b(tmp);
  nlohmann::json rest = nlohmann::json::object();
  for (const auto& [key, value] : j.items()) {
    if (key == "stereo")
      tmp.ortho.stereo = stereo::StereoOptions::FromJson(value, source + ": ortho.stereo");
    else
      rest[key] = value;
  }
  b.ortho.Read(rest, source);
  *o = tmp.ortho;
}

}  // namespace

DicorOptions DicorOptionsFromJson(const nlohmann::json& j, const std::string& source) {
  DicorOptions o;
  Binders b(o);
  if (!j.is_object()) throw Error(source + ": DICOR options must be an object");
  nlohmann::json top = nlohmann::json::object();
  for (const auto& [key, value] : j.items()) {
    if (key == "ortho") ReadOrtho(value, source, &o.ortho);
    else if (key == "preprocess") b.pre.Read(value, source);
    else if (key == "buffer") b.buf.Read(value, source);
    else if (key == "search") b.search.Read(value, source);
    else if (key == "analysis") b.analysis.Read(value, source);
    else top[key] = value;
  }
  b.top.Read(top, source);
  if (const std::string e = o.Check(); !e.empty()) throw Error(source + ": " + e);
  return o;
}

nlohmann::json DicorOptionsToJson(const DicorOptions& options) {
  DicorOptions o = options;
  Binders b(o);
  nlohmann::json j = b.top.Write();
  j["ortho"] = b.ortho.Write();
  j["ortho"]["stereo"] = o.ortho.stereo.ToJson();
  j["preprocess"] = b.pre.Write();
  j["buffer"] = b.buf.Write();
  j["search"] = b.search.Write();
  j["analysis"] = b.analysis.Write();
  return j;
}

}  // namespace alper::dicor
