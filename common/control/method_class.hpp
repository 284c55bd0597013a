#pragma once
// The class of a tuning method as the run records it: "analytical", "manual", or "metaheuristic"
// for any search tuner (pso, ...). The distributed loop's ControllerConfig carries the class (an
// IDL enum); the in-process recording stores the same word, so a run reads the same either way.
#include <string>

namespace tsmpc::control {

inline std::string method_class(const std::string& method) {
  return method == "analytical" || method == "manual" ? method : std::string("metaheuristic");
}

}  // namespace tsmpc::control
