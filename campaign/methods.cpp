#include "campaign/methods.h"

#include "core/error.h"
#include "localizers/cm/cm_localizer.h"
#include "localizers/cm/cm_options_io.h"
#include "localizers/dicor/dicor.h"
#include "localizers/dicor/dicor_options_io.h"
#include "localizers/tpt/options.h"
#include "localizers/tpt/tpt.h"

namespace alper::campaign {
namespace {

// Dead reckoning: answers its input pose. The baseline every localiser is
// compared with (its error is the input error), and the cheapest real
// method to exercise the campaign machinery with.
class DeadReckoning : public loc::Localizer {
 public:
  loc::LocalizerEstimate Process(const loc::LocalizerInput& in) override {
    loc::LocalizerEstimate e;
    e.frame = in.frame;
    e.estimated = true;
    e.world_from_rover = in.world_from_rover;
    e.covariance = in.covariance;
    return e;
  }
};

class DeadReckoningFactory : public loc::LocalizerFactory {
 public:
  std::string method() const override { return "dr"; }
  std::unique_ptr<loc::Localizer> NewRun(int, Rng&) const override {
    return std::make_unique<DeadReckoning>();
  }
};

void RequireNoOptions(const std::string& method, const nlohmann::json& options) {
  if (!options.is_object()) throw Error("method '" + method + "': options must be an object");
  for (const auto& [key, value] : options.items())
    throw Error("method '" + method + "': unknown option '" + key + "' (it takes none)");
}

}  // namespace

std::vector<MethodInfo> KnownMethods() {
  return {
      {"dr", "dead reckoning: the noisy input pose itself (baseline)", false},
      {"cm", "constellation matching of rocks from the local DEMs with the orbital landmark network", true},
      {"dicor", "dense ZNCC co-registration of the local orthomosaic with the orbital orthoimage", true},
      {"tpt", "operator tie-points tracked visually", false},
  };
}

const MethodInfo& FindMethod(const std::string& name) {
  static const std::vector<MethodInfo> methods = KnownMethods();
  for (const auto& m : methods)
    if (m.name == name) return m;
  std::string known;
  for (const auto& m : methods) known += (known.empty() ? "" : ", ") + m.name;
  throw Error("unknown localiser '" + name + "' (known: " + known + ")");
}

std::unique_ptr<loc::LocalizerFactory> MakeFactory(const std::string& method,
                                                   const Dataset& dataset,
                                                   const nlohmann::json& options) {
  FindMethod(method);
  if (method == "dr") {
    RequireNoOptions(method, options);
    return std::make_unique<DeadReckoningFactory>();
  }
  const std::string where = "method '" + method + "' options";
  if (method == "cm") return cm::MakeCmFactory(dataset, cm::CmOptionsFromJson(options, where));
  if (method == "dicor") return dicor::MakeDicorFactory(dataset, dicor::DicorOptionsFromJson(options, where));
  if (method == "tpt") {
    // The operator's click noise of a run is its noise configuration's
    // (feature_noise_px, orbital_noise_px): an options value would be ignored.
    if (const auto op = options.find("operator"); op != options.end() && op->is_object())
      for (const char* key : {"feature_noise_px", "orbital_noise_px"})
        if (op->contains(key))
          throw Error(where + ": 'operator." + key + "' is the noise configuration's '" + key +
                      "' here (a campaign's noise, alper localize's --feature-noise-px)");
    return tpt::MakeTptFactory(dataset, tpt::TptOptionsFromJson(options, where));
  }
  throw Error("localiser '" + method + "' has no factory");
}

}  // namespace alper::campaign
