#include "core/plants/plant_registry.hpp"

#include <mutex>
#include <utility>

#include "core/control/errors.hpp"
#include "core/plants/furuta.hpp"
#include "core/plants/qube.hpp"
#include "core/plants/seesaw.hpp"

namespace fulcrum::core {

namespace {

std::unique_ptr<Plant> only_default(std::unique_ptr<Plant> plant, const std::string& set) {
    if (!set.empty() && set != "default")
        throw ValueError("parameter_set", "the " + plant->id() + " has only the \"default\" parameter set");
    return plant;
}

struct Registry {
    std::mutex mutex;
    std::vector<std::pair<std::string, PlantFactory>> plants;
    Registry() {
        // The three rigs of the seed reports, with their default parameters: seed 000's
        // seesaw, the QUBE's "default" set (Quanser's values with seed 003's identified
        // dampings), seed 001's Listing 3.1.
        plants.emplace_back("seesaw", [](const std::string& set) { return only_default(std::make_unique<Seesaw>(), set); });
        plants.emplace_back("qube", [](const std::string& set) {
            return std::make_unique<Qube>(QubeParams::set(set.empty() ? "default" : set));
        });
        plants.emplace_back("furuta", [](const std::string& set) { return only_default(std::make_unique<Furuta>(), set); });
    }
};

Registry& registry() {
    static Registry r;
    return r;
}

}  // namespace

void register_plant(const std::string& id, PlantFactory factory) {
    Registry& r = registry();
    std::lock_guard<std::mutex> lock(r.mutex);
    for (auto& [known, f] : r.plants)
        if (known == id) {
            f = std::move(factory);
            return;
        }
    r.plants.emplace_back(id, std::move(factory));
}

std::vector<std::string> plant_ids() {
    Registry& r = registry();
    std::lock_guard<std::mutex> lock(r.mutex);
    std::vector<std::string> out;
    for (const auto& p : r.plants) out.push_back(p.first);
    return out;
}

std::string default_plant_id() { return plant_ids().front(); }

std::unique_ptr<Plant> make_plant(const std::string& id, const std::string& parameter_set) {
    PlantFactory factory;
    {
        Registry& r = registry();
        std::lock_guard<std::mutex> lock(r.mutex);
        for (const auto& p : r.plants)
            if (p.first == id) factory = p.second;
    }
    if (!factory) {
        std::string known;
        for (const auto& k : plant_ids()) known += (known.empty() ? "" : ", ") + k;
        throw ValueError("plant", "unknown plant \"" + id + "\"; known: " + known);
    }
    return factory(parameter_set);
}

}  // namespace fulcrum::core
