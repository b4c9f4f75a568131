#include "alper/core/error.h"
#include "alper/localizers/common/method.h"

namespace alper::loc {
namespace {

class DeadReckoning : public Localizer {
 public:
  LocalizerEstimate Process(const LocalizerInput& in) override {
    LocalizerEstimate e;
    e.frame = in.frame;
    e.estimated = true;
    e.world_from_rover = in.world_from_rover;
    e.covariance = in.covariance;
    return e;
  }
};

class DeadReckoningFactory : public LocalizerFactory {
 public:
  std::string method() const override { return "dr"; }
  std::unique_ptr<Localizer> NewRun(int, Rng&) const override { return std::make_unique<DeadReckoning>(); }
};

}  // namespace

Method DeadReckoningMethod() {
  Method m;
  m.name = "dr";
  m.description = "dead reckoning: the noisy input pose itself (baseline)";
  m.stop_at_first_estimate = false;
  m.check_options = [](const nlohmann::json& options, const std::string&) {
    if (!options.is_object()) throw Error("method 'dr': options must be an object");
    for (const auto& [key, value] : options.items())
      throw Error("method 'dr': unknown option '" + key + "' (it takes none)");
  };
  m.make_factory = [check = m.check_options](const Dataset&, const nlohmann::json& options, const std::string& where) {
    check(options, where);
    return std::unique_ptr<LocalizerFactory>(std::make_unique<DeadReckoningFactory>());
  };
  m.default_options = [] { return nlohmann::json::object(); };
  return m;
}

}  // namespace alper::loc
