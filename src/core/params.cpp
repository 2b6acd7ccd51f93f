#include "core/params.h"

#include <cmath>
#include <stdexcept>

#include "core/error.h"

namespace restir {

void Params::setFromString(const std::string& s) {
  auto eq = s.find('=');
  if (eq == std::string::npos || eq == 0) throw InputError("--set '" + s + "': expected key=value");
  std::string key = s.substr(0, eq);
  if (given_.count(key)) throw InputError("--set key '" + key + "' given twice");
  given_[key] = s.substr(eq + 1);
}

const std::string* Params::find(const std::string& key) {
  auto it = given_.find(key);
  return it == given_.end() ? nullptr : &it->second;
}

double Params::getFloat(const std::string& key, double def, double lo, double hi) {
  double v = def;
  if (const std::string* s = find(key)) {
    size_t used = 0;
    try {
      v = std::stod(*s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s->size() || !std::isfinite(v)) throw InputError("--set " + key + "=" + *s + ": not a finite number");
  }
  if (v < lo || v > hi)
    throw InputError("--set " + key + "=" + std::to_string(v) + ": out of range [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
  used_[key] = v;
  return v;
}

int64_t Params::getInt(const std::string& key, int64_t def, int64_t lo, int64_t hi) {
  int64_t v = def;
  if (const std::string* s = find(key)) {
    size_t used = 0;
    try {
      v = std::stoll(*s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s->size()) throw InputError("--set " + key + "=" + *s + ": not an integer");
  }
  if (v < lo || v > hi)
    throw InputError("--set " + key + "=" + std::to_string(v) + ": out of range [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
  used_[key] = v;
  return v;
}

bool Params::getBool(const std::string& key, bool def) {
  bool v = def;
  if (const std::string* s = find(key)) {
    if (*s == "true" || *s == "1" || *s == "on")
      v = true;
    else if (*s == "false" || *s == "0" || *s == "off")
      v = false;
    else
      throw InputError("--set " + key + "=" + *s + ": expected true or false");
  }
  used_[key] = v;
  return v;
}

std::string Params::getString(const std::string& key, const std::string& def, const std::vector<std::string>& choices) {
  std::string v = def;
  if (const std::string* s = find(key)) v = *s;
  if (!choices.empty()) {
    bool ok = false;
    std::string list;
    for (const auto& c : choices) {
      ok = ok || c == v;
      list += (list.empty() ? "" : "|") + c;
    }
    if (!ok) throw InputError("--set " + key + "=" + v + ": expected one of " + list);
  }
  used_[key] = v;
  return v;
}

void Params::checkAllUsed() const {
  for (const auto& [key, value] : given_)
    if (!used_.count(key)) throw InputError("--set " + key + "=" + value + ": unknown key for this scene and method");
}

nlohmann::json Params::used() const {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : used_) j[k] = v;
  return j;
}

}  // namespace restir
