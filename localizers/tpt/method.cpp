#include "alper/core/error.h"
#include "alper/localizers/tpt/options.h"
#include "alper/localizers/tpt/tpt.h"

namespace alper::tpt {

namespace {

TptOptions CheckedOptions(const nlohmann::json& options, const std::string& where) {
  // The operator's click noise of a run is its noise configuration's
  // (feature_noise_px, orbital_noise_px): an options value would be ignored.
  if (const auto op = options.find("operator"); op != options.end() && op->is_object())
    for (const char* key : {"feature_noise_px", "orbital_noise_px"})
      if (op->contains(key))
        throw Error(where + ": 'operator." + key + "' is the noise configuration's '" + key +
                    "' here (a campaign's noise, alper localize's --feature-noise-px)");
  return TptOptionsFromJson(options, where);
}

}  // namespace

loc::Method TptMethod() {
  loc::Method m;
  m.name = "tpt";
  m.description = "operator tie-points tracked visually";
  m.stop_at_first_estimate = false;
  m.make_factory = [](const Dataset& dataset, const nlohmann::json& options, const std::string& where) {
    return MakeTptFactory(dataset, CheckedOptions(options, where));
  };
  m.check_options = [](const nlohmann::json& options, const std::string& where) { CheckedOptions(options, where); };
  m.default_options = [] { return TptOptions().ToJson(); };
  return m;
}

}  // namespace alper::tpt
