#pragma once
// The plants the product knows, by id. Adding a rig is its plant file plus one line in
// plant_registry.cpp (and, optionally, a schematic in web/js/schematics.js). Tests register
// plants of their own with register_plant() before they start a server.
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/plants/plant.hpp"

namespace fulcrum::core {

// Makes a plant with the named parameter set ("" = the plant's default); throws
// ValueError("parameter_set") for a set it does not have.
using PlantFactory = std::function<std::unique_ptr<Plant>(const std::string& parameter_set)>;

// Adds (or replaces) a plant. Thread-safe; meant for start-up.
void register_plant(const std::string& id, PlantFactory factory);

// ValueError("plant") for an unknown id, listing the known ones. `parameter_set` picks a
// named parameter set ("" = the plant's default; the QUBE also has "quanser");
// ValueError("parameter_set") for a name the plant does not have.
std::unique_ptr<Plant> make_plant(const std::string& id, const std::string& parameter_set = "");
// In registration order: the built-in rigs first.
std::vector<std::string> plant_ids();
// The plant a new user starts on (the first registered).
std::string default_plant_id();

}  // namespace fulcrum::core
