#include "alper/localizers/cm/cm_localizer.h"
#include "alper/localizers/cm/cm_options_io.h"

namespace alper::cm {

loc::Method CmMethod() {
  loc::Method m;
  m.name = "cm";
  m.description = "constellation matching of rocks from the local DEMs with the orbital landmark network";
  m.stop_at_first_estimate = true;
  m.make_factory = [](const Dataset& dataset, const nlohmann::json& options, const std::string& where) {
    return MakeCmFactory(dataset, CmOptionsFromJson(options, where));
  };
  m.check_options = [](const nlohmann::json& options, const std::string& where) { CmOptionsFromJson(options, where); };
  m.default_options = [] { return ToJson(CmOptions()); };
  return m;
}

}  // namespace alper::cm
