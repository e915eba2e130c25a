// Placeholder until the recognition lands (issue 3).
#include <iostream>

#include "commands.h"

namespace circdiag::cli {
static int not_yet(const char* verb) {
  std::cerr << "circdiag " << verb << ": the recognition is not built yet\n";
  return 1;
}
int cmd_train(const std::vector<std::string>&) { return not_yet("train"); }
int cmd_evaluate(const std::vector<std::string>&) { return not_yet("evaluate"); }
int cmd_image(const std::vector<std::string>&) { return not_yet("image"); }
}  // namespace circdiag::cli
