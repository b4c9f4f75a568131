// `alper methods [NAME]`: the localisers campaigns and `alper localize` can
// run, or one method's default options (the JSON a campaign's
// {"method": NAME, "options": {...}} or `alper localize --options` takes).
#include <cstdio>
#include <memory>
#include <string>

#include "alper/apps/commands.h"
#include "alper/localizers/registry.h"

namespace alper::apps {

void AddMethodsCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("methods", "The localisers, or one method's default options as JSON");
  auto name = std::make_shared<std::string>();
  cmd->add_option("name", *name, "a method: print its default options");
  cmd->callback([name] {
    if (!name->empty()) {
      std::printf("%s\n", loc::FindMethod(*name).default_options().dump(2).c_str());
      return;
    }
    for (const loc::Method& m : loc::Methods())
      std::printf("%-6s %-28s %s\n", m.name.c_str(),
                  m.stop_at_first_estimate ? "runs stop at the first fix" : "runs cover the segment",
                  m.description.c_str());
  });
}

}  // namespace alper::apps
