#include "formfind/model_spec.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <stdexcept>

#include "formfind/model_json.h"

namespace tensegrity {
namespace {

bool EndsWithIgnoringCase(const std::string& text, const std::string& suffix) {
  if (text.size() < suffix.size()) return false;
  return std::equal(suffix.rbegin(), suffix.rend(), text.rbegin(), [](char a, char b) {
    return std::tolower(static_cast<unsigned char>(a)) == std::tolower(static_cast<unsigned char>(b));
  });
}

[[noreturn]] void Fail(const std::string& spec, const std::string& message) {
  throw std::invalid_argument("model '" + spec + "': " + message);
}

}  // namespace

std::string ModelSpecForms() {
  return "  six-strut            the paper's six-strut ball (Table 1 parameters)\n"
         "  prism:N              a regular N-strut prism, N an integer >= 3 (prism:3, prism:4, ...)\n"
         "  PATH.yaml, PATH.yml  an NTRT structure file\n"
         "  PATH.json            a native model file (format \"tensegrity-model\")\n";
}

Structure LoadModel(const std::string& spec, const ModelLoadOptions& options) {
  if (spec == "six-strut") return SixStrutBall(options.six_strut);
  if (spec.rfind("prism:", 0) == 0) {
    const std::string count = spec.substr(6);
    long long n = 0;
    const char* end = count.data() + count.size();
    const auto [stop, error] = std::from_chars(count.data(), end, n);
    if (count.empty() || error == std::errc::invalid_argument || stop != end) {
      Fail(spec, "the number of struts '" + count + "' is not an integer; write prism:N with N an integer >= 3");
    }
    if (error == std::errc::result_out_of_range || n > 1000000) {
      Fail(spec, "the number of struts '" + count + "' is too large; N must be an integer in [3, 1000000]");
    }
    if (n < 3) Fail(spec, std::to_string(n) + " struts; a prism needs N >= 3 (prism:3 is the smallest)");
    PrismOptions prism = options.prism;
    prism.num_struts = static_cast<int>(n);
    return RegularPrism(prism);
  }
  if (EndsWithIgnoringCase(spec, ".yaml") || EndsWithIgnoringCase(spec, ".yml")) {
    return LoadNtrtYaml(spec, options.ntrt);
  }
  if (EndsWithIgnoringCase(spec, ".json")) return LoadModelJson(spec);
  Fail(spec, "not a model name nor a .yaml/.yml/.json file; the accepted forms are:\n" + ModelSpecForms());
}

}  // namespace tensegrity
