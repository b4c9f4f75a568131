#include "alper/localizers/registry.h"

#include "alper/core/error.h"
#include "alper/localizers/cm/cm_localizer.h"
#include "alper/localizers/dicor/dicor.h"
#include "alper/localizers/tpt/tpt.h"

namespace alper::loc {
namespace {

std::deque<Method>& Registry() {
  static std::deque<Method> methods = {
      DeadReckoningMethod(),
      cm::CmMethod(),
      dicor::DicorMethod(),
      tpt::TptMethod(),
  };
  return methods;
}

}  // namespace

const std::deque<Method>& Methods() { return Registry(); }

const Method& FindMethod(const std::string& name) {
  for (const Method& m : Methods())
    if (m.name == name) return m;
  std::string known;
  for (const Method& m : Methods()) known += (known.empty() ? "" : ", ") + m.name;
  throw Error("unknown localiser '" + name + "' (known: " + known + ")");
}

void RegisterMethod(Method method) {
  if (method.name.empty()) throw Error("RegisterMethod: the method has no name");
  if (!method.make_factory) throw Error("RegisterMethod: method '" + method.name + "' has no factory");
  for (const Method& m : Methods())
    if (m.name == method.name) throw Error("RegisterMethod: method '" + method.name + "' is already registered");
  if (!method.default_options) method.default_options = [] { return nlohmann::json::object(); };
  Registry().push_back(std::move(method));
}

std::unique_ptr<LocalizerFactory> MakeFactory(const std::string& method, const Dataset& dataset,
                                              const nlohmann::json& options) {
  return FindMethod(method).make_factory(dataset, options, "method '" + method + "' options");
}

void CheckOptions(const std::string& method, const nlohmann::json& options) {
  const Method& m = FindMethod(method);
  if (m.check_options) m.check_options(options, "method '" + method + "' options");
}

}  // namespace alper::loc
