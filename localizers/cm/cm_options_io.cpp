#include "alper/localizers/cm/cm_options_io.h"

#include <functional>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "alper/core/error.h"
#include "alper/core/json_io.h"

namespace alper::cm {
namespace {

// The value of an enum option from its name: `names` lists (name, value);
// anything else is refused naming the option and the value.
template <typename E>
E EnumFromName(const std::string& src, const std::string& name, const std::vector<std::pair<std::string, E>>& names) {
  for (const auto& [n, e] : names)
    if (n == name) return e;
  std::string list;
  for (size_t i = 0; i < names.size(); ++i)
    list += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + ("\"" + names[i].first + "\"");
  throw Error(src + ": must be " + list + ", got \"" + name + "\"");
}

template <typename E>
std::string EnumName(E value, const std::vector<std::pair<std::string, E>>& names) {
  for (const auto& [n, e] : names)
    if (e == value) return n;
  throw Error("EnumName: value " + std::to_string(static_cast<int>(value)) + " has no name");
}

const std::vector<std::pair<std::string, GroundModel>> kGroundModels = {{"planes", GroundModel::kPlanes},
                                                                        {"quadratic", GroundModel::kQuadratic}};
const std::vector<std::pair<std::string, OrbitalSource>> kOrbitalSources = {
    {"operator", OrbitalSource::kSimulatedOperator},
    {"file", OrbitalSource::kLandmarkFile},
    {"detector", OrbitalSource::kDetector}};
const std::vector<std::pair<std::string, DemSource>> kDemSources = {{"stereo", DemSource::kStereo},
                                                                    {"depth", DemSource::kDepth}};

// A table of (key, writer, reader) for one struct.
template <typename S>
class Fields {
 public:
  template <typename T>
  Fields& Add(const std::string& key, T S::*member) {
    write_[key] = [member](const S& s) { return nlohmann::json(s.*member); };
    read_[key] = [member, key](S& s, const nlohmann::json& v, const std::string& src) {
      s.*member = JsonGet<T>(nlohmann::json{{"v", v}}, "v", src + ": key '" + key + "'");
    };
    order_.push_back(key);
    return *this;
  }
  // An enum member, written and read by the names of `names`.
  template <typename E>
  Fields& AddEnum(const std::string& key, E S::*member, const std::vector<std::pair<std::string, E>>& names) {
    write_[key] = [member, names](const S& s) { return nlohmann::json(EnumName(s.*member, names)); };
    read_[key] = [member, key, names](S& s, const nlohmann::json& v, const std::string& src) {
      const std::string where = src + ": key '" + key + "'";
      s.*member = EnumFromName(where, JsonGet<std::string>(nlohmann::json{{"v", v}}, "v", where), names);
    };
    order_.push_back(key);
    return *this;
  }
  template <typename Sub>
  Fields& Nest(const std::string& key, Sub S::*member, const Fields<Sub>& sub) {
    write_[key] = [member, sub](const S& s) { return sub.Write(s.*member); };
    read_[key] = [member, sub, key](S& s, const nlohmann::json& v, const std::string& src) {
      sub.Read(v, src + "." + key, &(s.*member));
    };
    order_.push_back(key);
    return *this;
  }
  nlohmann::json Write(const S& s) const {
    nlohmann::json j = nlohmann::json::object();
    for (const auto& k : order_) j[k] = write_.at(k)(s);
    return j;
  }
  void Read(const nlohmann::json& j, const std::string& src, S* s) const {
    if (!j.is_object()) throw Error(src + ": must be an object");
    for (auto it = j.begin(); it != j.end(); ++it) {
      const auto r = read_.find(it.key());
      if (r == read_.end()) throw Error(src + ": unknown key '" + it.key() + "'");
      r->second(*s, it.value(), src);
    }
  }

 private:
  std::vector<std::string> order_;
  std::map<std::string, std::function<nlohmann::json(const S&)>> write_;
  std::map<std::string, std::function<void(S&, const nlohmann::json&, const std::string&)>> read_;
};

Fields<PlaneFitOptions> PlaneFields() {
  Fields<PlaneFitOptions> f;
  f.Add("ransac_iterations", &PlaneFitOptions::ransac_iterations)
      .Add("score_points", &PlaneFitOptions::score_points)
      .Add("inlier_threshold_m", &PlaneFitOptions::inlier_threshold_m)
      .Add("inlier_threshold_sigmas", &PlaneFitOptions::inlier_threshold_sigmas)
      .Add("max_slope", &PlaneFitOptions::max_slope)
      .Add("below_penalty", &PlaneFitOptions::below_penalty)
      .Add("refinement_iterations", &PlaneFitOptions::refinement_iterations);
  return f;
}

Fields<DemNoiseModel> NoiseFields() {
  Fields<DemNoiseModel> f;
  f.Add("sigma0_m", &DemNoiseModel::sigma0_m).Add("per_m2", &DemNoiseModel::per_m2);
  return f;
}

Fields<RockExtractionOptions> ExtractionFields() {
  Fields<RockExtractionOptions> f;
  f.Add("cell_size_m", &RockExtractionOptions::cell_size_m)
      .Add("min_cell_valid_fraction", &RockExtractionOptions::min_cell_valid_fraction)
      .Add("min_cell_points", &RockExtractionOptions::min_cell_points)
      .AddEnum("ground_model", &RockExtractionOptions::ground_model, kGroundModels)
      .Add("ground_margin_m", &RockExtractionOptions::ground_margin_m)
      .Add("quadratic_iterations", &RockExtractionOptions::quadratic_iterations)
      .Nest("plane", &RockExtractionOptions::plane, PlaneFields())
      .Nest("noise", &RockExtractionOptions::noise, NoiseFields())
      .Add("height_threshold_m", &RockExtractionOptions::height_threshold_m)
      .Add("height_threshold_sigmas", &RockExtractionOptions::height_threshold_sigmas)
      .Add("ground_window_m", &RockExtractionOptions::ground_window_m)
      .Add("opening_size_px", &RockExtractionOptions::opening_size_px)
      .Add("min_diameter_m", &RockExtractionOptions::min_diameter_m)
      .Add("max_diameter_m", &RockExtractionOptions::max_diameter_m)
      .Add("min_height_m", &RockExtractionOptions::min_height_m)
      .Add("max_height_m", &RockExtractionOptions::max_height_m)
      .Add("min_height_ratio", &RockExtractionOptions::min_height_ratio)
      .Add("min_peak_sigmas", &RockExtractionOptions::min_peak_sigmas)
      .Add("max_elongation", &RockExtractionOptions::max_elongation)
      .Add("min_range_m", &RockExtractionOptions::min_range_m)
      .Add("max_range_m", &RockExtractionOptions::max_range_m)
      .Add("position_sigma0_m", &RockExtractionOptions::position_sigma0_m)
      .Add("position_sigma_per_m2", &RockExtractionOptions::position_sigma_per_m2);
  return f;
}

Fields<OdometryDriftModel> DriftFields() {
  Fields<OdometryDriftModel> f;
  f.Add("position_sigma_per_sqrt_m", &OdometryDriftModel::position_sigma_per_sqrt_m)
      .Add("systematic_per_m", &OdometryDriftModel::systematic_per_m)
      .Add("heading_sigma_per_sqrt_m", &OdometryDriftModel::heading_sigma_per_sqrt_m)
      .Add("use_input_covariance", &OdometryDriftModel::use_input_covariance);
  return f;
}

Fields<LocalNetworkOptions> NetworkFields() {
  Fields<LocalNetworkOptions> f;
  f.Nest("drift", &LocalNetworkOptions::drift, DriftFields())
      .Add("merge_gate_sigmas", &LocalNetworkOptions::merge_gate_sigmas)
      .Add("merge_min_radius_m", &LocalNetworkOptions::merge_min_radius_m)
      .Add("merge_max_radius_m", &LocalNetworkOptions::merge_max_radius_m)
      .Add("min_observations", &LocalNetworkOptions::min_observations)
      .Add("unconfirmed_timeout_m", &LocalNetworkOptions::unconfirmed_timeout_m)
      .Add("unconfirmed_timeout_steps", &LocalNetworkOptions::unconfirmed_timeout_steps)
      .Add("max_relative_sigma_m", &LocalNetworkOptions::max_relative_sigma_m)
      .Add("max_landmarks", &LocalNetworkOptions::max_landmarks)
      .Add("fragment_radius_m", &LocalNetworkOptions::fragment_radius_m)
      .Add("correct_steps", &LocalNetworkOptions::correct_steps)
      .Add("correction_min_pairs", &LocalNetworkOptions::correction_min_pairs);
  return f;
}

Fields<TripletIndexOptions> IndexFields() {
  Fields<TripletIndexOptions> f;
  f.Add("min_side_m", &TripletIndexOptions::min_side_m)
      .Add("max_side_m", &TripletIndexOptions::max_side_m)
      .Add("min_angle_deg", &TripletIndexOptions::min_angle_deg)
      .Add("max_entries", &TripletIndexOptions::max_entries);
  return f;
}

Fields<loc::Rigid2dFitOptions> FitFields() {
  Fields<loc::Rigid2dFitOptions> f;
  f.Add("max_iterations", &loc::Rigid2dFitOptions::max_iterations)
      .Add("scale_covariance_by_residuals", &loc::Rigid2dFitOptions::scale_covariance_by_residuals)
      .Add("only_inflate", &loc::Rigid2dFitOptions::only_inflate);
  return f;
}

Fields<ConstellationMatchingOptions> MatchingFields() {
  using M = ConstellationMatchingOptions;
  Fields<M> f;
  f.Add("min_landmarks", &M::min_landmarks)
      .Nest("index", &M::index, IndexFields())
      .Add("index_margin_m", &M::index_margin_m)
      .Add("max_local_triangles", &M::max_local_triangles)
      .Add("max_hypotheses", &M::max_hypotheses)
      .Add("budget_density_m2", &M::budget_density_m2)
      .Add("side_tolerance_sigmas", &M::side_tolerance_sigmas)
      .Add("window_sigmas", &M::window_sigmas)
      .Add("min_window_radius_m", &M::min_window_radius_m)
      .Add("min_window_yaw_deg", &M::min_window_yaw_deg)
      .Add("gate_sigmas", &M::gate_sigmas)
      .Add("use_prior", &M::use_prior)
      .Add("inlier_prior", &M::inlier_prior)
      .Add("min_confident_height_m", &M::min_confident_height_m)
      .Add("confident_height_m", &M::confident_height_m)
      .Add("min_confident_diameter_m", &M::min_confident_diameter_m)
      .Add("confident_diameter_m", &M::confident_diameter_m)
      .Add("min_score", &M::min_score)
      .Add("min_extra_inliers", &M::min_extra_inliers)
      .Add("ambiguity_margin", &M::ambiguity_margin)
      .Add("ambiguity_margin_per_log_hypothesis", &M::ambiguity_margin_per_log_hypothesis)
      .Add("min_score_per_log_hypothesis", &M::min_score_per_log_hypothesis)
      .Add("distinct_m", &M::distinct_m)
      .Add("distinct_yaw_deg", &M::distinct_yaw_deg)
      .Add("early_stop_score", &M::early_stop_score)
      .Add("rescore_refined", &M::rescore_refined)
      .Add("incremental", &M::incremental)
      .Add("bounded_scoring", &M::bounded_scoring)
      .Add("whole_search_min_hypotheses", &M::whole_search_min_hypotheses)
      .Add("null_searches", &M::null_searches)
      .Add("null_margin", &M::null_margin)
      .Nest("fit", &M::fit, FitFields());
  return f;
}

Fields<SimulatedOperatorOptions> OperatorFields() {
  using O = SimulatedOperatorOptions;
  Fields<O> f;
  f.Add("min_diameter_m", &O::min_diameter_m)
      .Add("click_sigma_px", &O::click_sigma_px)
      .Add("miss_rate", &O::miss_rate)
      .Add("spurious_rate", &O::spurious_rate)
      .Add("declared_sigma_px", &O::declared_sigma_px)
      .Add("border_px", &O::border_px);
  return f;
}

Fields<OrbitalRockDetectorOptions> DetectorFields() {
  using D = OrbitalRockDetectorOptions;
  Fields<D> f;
  f.Add("scales_px", &D::scales_px)
      .Add("shadow_length_ratio", &D::shadow_length_ratio)
      .Add("background_window_px", &D::background_window_px)
      .Add("min_contrast_sigmas", &D::min_contrast_sigmas)
      .Add("min_darkness", &D::min_darkness)
      .Add("nms_radius_px", &D::nms_radius_px)
      .Add("rock_offset_ratio", &D::rock_offset_ratio)
      .Add("declared_sigma_px", &D::declared_sigma_px)
      .Add("max_detections", &D::max_detections);
  return f;
}

}  // namespace

nlohmann::json ToJson(const RockExtractionOptions& o) {
  nlohmann::json j = ExtractionFields().Write(o);
  j["sensor_in_level"] = {o.sensor_in_level.x(), o.sensor_in_level.y()};
  return j;
}

nlohmann::json ToJson(const CmOptions& o) {
  return {{"extraction", ToJson(o.extraction)},
          {"network", NetworkFields().Write(o.network)},
          {"matching", MatchingFields().Write(o.matching)},
          {"orbital_source", EnumName(o.orbital_source, kOrbitalSources)},
          {"operator", OperatorFields().Write(o.operator_picks)},
          {"detector", DetectorFields().Write(o.detector)},
          {"landmark_file", o.landmark_file},
          {"dem_source", EnumName(o.dem_source, kDemSources)},
          {"stereo", o.stereo.ToJson()},
          {"min_new_landmarks", o.min_new_landmarks},
          {"min_new_landmarks_after_estimate", o.min_new_landmarks_after_estimate}};
}

CmOptions CmOptionsFromJson(const nlohmann::json& j, const std::string& source) {
  CmOptions o;
  if (!j.is_object()) throw Error(source + ": CM options must be an object");
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string& k = it.key();
    const nlohmann::json& v = it.value();
    const std::string src = source + "." + k;
    if (k == "extraction") {
      nlohmann::json e = v;
      if (e.is_object() && e.contains("sensor_in_level")) {
        const auto& s = e["sensor_in_level"];
        if (!s.is_array() || s.size() != 2 || !s[0].is_number() || !s[1].is_number())
          throw Error(src + ": key 'sensor_in_level' must be [x, y]");
        o.extraction.sensor_in_level = {s[0].get<double>(), s[1].get<double>()};
        e.erase("sensor_in_level");
      }
      ExtractionFields().Read(e, src, &o.extraction);
    } else if (k == "network") {
      NetworkFields().Read(v, src, &o.network);
    } else if (k == "matching") {
      MatchingFields().Read(v, src, &o.matching);
    } else if (k == "operator") {
      OperatorFields().Read(v, src, &o.operator_picks);
    } else if (k == "detector") {
      DetectorFields().Read(v, src, &o.detector);
    } else if (k == "orbital_source") {
      o.orbital_source = EnumFromName(src, JsonGet<std::string>(j, k, source), kOrbitalSources);
    } else if (k == "dem_source") {
      o.dem_source = EnumFromName(src, JsonGet<std::string>(j, k, source), kDemSources);
    } else if (k == "stereo") {
      o.stereo = stereo::StereoOptions::FromJson(v, src);
    } else if (k == "landmark_file") {
      o.landmark_file = JsonGet<std::string>(j, k, source);
    } else if (k == "min_new_landmarks") {
      o.min_new_landmarks = JsonGet<int>(j, k, source);
    } else if (k == "min_new_landmarks_after_estimate") {
      o.min_new_landmarks_after_estimate = JsonGet<int>(j, k, source);
    } else {
      throw Error(source + ": unknown key '" + k + "'");
    }
  }
  o.Check();
  return o;
}

}  // namespace alper::cm
