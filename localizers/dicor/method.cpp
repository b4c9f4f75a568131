#include "alper/localizers/dicor/dicor.h"
#include "alper/localizers/dicor/dicor_options_io.h"

namespace alper::dicor {

loc::Method DicorMethod() {
  loc::Method m;
  m.name = "dicor";
  m.description = "dense ZNCC co-registration of the local orthomosaic with the orbital orthoimage";
  m.stop_at_first_estimate = true;
  m.make_factory = [](const Dataset& dataset, const nlohmann::json& options, const std::string& where) {
    return std::unique_ptr<loc::LocalizerFactory>(MakeDicorFactory(dataset, DicorOptionsFromJson(options, where)));
  };
  m.check_options = [](const nlohmann::json& options, const std::string& where) {
    DicorOptionsFromJson(options, where);
  };
  m.default_options = [] { return DicorOptionsToJson(DicorOptions()); };
  return m;
}

}  // namespace alper::dicor
