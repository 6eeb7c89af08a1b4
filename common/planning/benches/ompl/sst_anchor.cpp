// OMPL control::SST on one of our neutral JSON scenes, as the anchor of `aura bench
// planners --ompl`. Same propagator (closed-form car arc, exact double integrator), same
// metric (OMPL compound-space distance with the scene's weights), same radii, goal bias,
// control duration (propagation step = collision step, min = max duration) and validity.
// Prints one JSON line: iterations, seconds, first_solution_s, cost, cost_at,
// first_solution_iterations (both read at the end of a 50 ms slice).
//
// Build: g++ -O2 -std=c++17 sst_anchor.cpp -I/usr/include/ompl-1.5 -I/usr/include/eigen3 -lompl -o sst_anchor
// Run:   ./sst_anchor SCENE.json SECONDS SEED
#include <ompl/base/goals/GoalState.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/spaces/SE2StateSpace.h>
#include <ompl/control/SimpleSetup.h>
#include <ompl/control/planners/sst/SST.h>
#include <ompl/control/spaces/RealVectorControlSpace.h>
#include <ompl/util/RandomNumbers.h>
#include <ompl/util/Console.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>

namespace ob = ompl::base;
namespace oc = ompl::control;
using json = nlohmann::json;

// Every SST iteration samples exactly one control: counting samples counts iterations.
static long long g_iterations = 0;
class CountingSampler : public oc::RealVectorControlUniformSampler {
public:
    using oc::RealVectorControlUniformSampler::RealVectorControlUniformSampler;
    void sample(oc::Control *c) override {
        ++g_iterations;
        oc::RealVectorControlUniformSampler::sample(c);
    }
};

struct Obstacle { bool box; double a[3], b[3]; double r; };

int main(int argc, char **argv) {
    if (argc != 4) { std::cerr << "usage: sst_anchor SCENE.json SECONDS SEED\n"; return 1; }
    ompl::msg::setLogLevel(ompl::msg::LOG_NONE);
    ompl::RNG::setSeed(std::stoul(argv[3]));
    const double seconds = std::stod(argv[2]);
    json s = json::parse(std::ifstream(argv[1]));
    const bool car = s["system"] == "kinematic_car";
    const int dims = car ? 2 : 3;
    const double radius = s["robot_radius"];
    std::vector<Obstacle> obstacles;
    for (auto &o : s["obstacles"]) {
        Obstacle ob{};
        if (o.contains("box")) {
            ob.box = true;
            for (int i = 0; i < dims; ++i) { ob.a[i] = o["box"]["min"][i]; ob.b[i] = o["box"]["max"][i]; }
        } else {
            for (int i = 0; i < dims; ++i) ob.a[i] = o["circle"]["center"][i];
            ob.r = o["circle"]["radius"];
        }
        obstacles.push_back(ob);
    }
    double lo[3], hi[3];
    for (int i = 0; i < dims; ++i) { lo[i] = s["bounds"]["min"][i]; hi[i] = s["bounds"]["max"][i]; }
    auto position_valid = [&](const double *p) {
        for (int i = 0; i < dims; ++i) if (p[i] < lo[i] || p[i] > hi[i]) return false;
        for (auto &o : obstacles) {
            double d2 = 0;
            for (int i = 0; i < dims; ++i) {
                double d = o.box ? std::max({o.a[i] - p[i], p[i] - o.b[i], 0.0}) : p[i] - o.a[i];
                d2 += d * d;
            }
            double d = o.box ? std::sqrt(d2) : std::max(std::sqrt(d2) - o.r, 0.0);
            if (d <= radius) return false;
        }
        return true;
    };

    ob::StateSpacePtr space;
    oc::ControlSpacePtr cspace;
    if (car) {
        auto se2 = std::make_shared<ob::SE2StateSpace>();
        ob::RealVectorBounds b(2);
        for (int i = 0; i < 2; ++i) { b.setLow(i, lo[i]); b.setHigh(i, hi[i]); }
        se2->setBounds(b);
        se2->setSubspaceWeight(0, s["metric"]["position_weight"]);
        se2->setSubspaceWeight(1, s["metric"]["angle_weight"]);
        space = se2;
        cspace = std::make_shared<oc::RealVectorControlSpace>(space, 2);
        ob::RealVectorBounds cb(2);
        cb.setLow(0, s["dynamics"]["speed"][0]); cb.setHigh(0, s["dynamics"]["speed"][1]);
        cb.setLow(1, s["dynamics"]["steering"][0]); cb.setHigh(1, s["dynamics"]["steering"][1]);
        cspace->as<oc::RealVectorControlSpace>()->setBounds(cb);
    } else {
        auto pos = std::make_shared<ob::RealVectorStateSpace>(3);
        auto vel = std::make_shared<ob::RealVectorStateSpace>(3);
        ob::RealVectorBounds pb(3), vb(3);
        for (int i = 0; i < 3; ++i) {
            pb.setLow(i, lo[i]); pb.setHigh(i, hi[i]);
            vb.setLow(i, s["dynamics"]["velocity"][0]); vb.setHigh(i, s["dynamics"]["velocity"][1]);
        }
        pos->setBounds(pb); vel->setBounds(vb);
        space = std::make_shared<ob::CompoundStateSpace>();
        space->as<ob::CompoundStateSpace>()->addSubspace(pos, s["metric"]["position_weight"]);
        space->as<ob::CompoundStateSpace>()->addSubspace(vel, s["metric"]["velocity_weight"]);
        cspace = std::make_shared<oc::RealVectorControlSpace>(space, 3);
        ob::RealVectorBounds cb(3);
        for (int i = 0; i < 3; ++i) { cb.setLow(i, s["dynamics"]["acceleration"][0]); cb.setHigh(i, s["dynamics"]["acceleration"][1]); }
        cspace->as<oc::RealVectorControlSpace>()->setBounds(cb);
    }
    cspace->setControlSamplerAllocator([](const oc::ControlSpace *cs) { return std::make_shared<CountingSampler>(cs); });

    oc::SimpleSetup ss(cspace);
    auto si = ss.getSpaceInformation();
    const double wheelbase = car ? (double)s["dynamics"]["wheelbase"] : 0.0;
    ss.setStatePropagator([&](const ob::State *from, const oc::Control *c, double t, ob::State *to) {
        const double *u = c->as<oc::RealVectorControlSpace::ControlType>()->values;
        if (car) {
            auto *a = from->as<ob::SE2StateSpace::StateType>();
            auto *b = to->as<ob::SE2StateSpace::StateType>();
            double th = a->getYaw(), k = std::tan(u[1]) / wheelbase, d = u[0] * t, w = d * k;
            if (std::fabs(w) < 1e-9) {
                b->setXY(a->getX() + d * std::cos(th), a->getY() + d * std::sin(th));
            } else {
                b->setXY(a->getX() + (std::sin(th + w) - std::sin(th)) / k, a->getY() - (std::cos(th + w) - std::cos(th)) / k);
            }
            b->setYaw(th + w);
            space->enforceBounds(to);  // wraps the angle only: positions are checked for validity
        } else {
            auto *ap = from->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(0)->values;
            auto *av = from->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(1)->values;
            auto *bp = to->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(0)->values;
            auto *bv = to->as<ob::CompoundState>()->as<ob::RealVectorStateSpace::StateType>(1)->values;
            for (int i = 0; i < 3; ++i) { bp[i] = ap[i] + av[i] * t + 0.5 * u[i] * t * t; bv[i] = av[i] + u[i] * t; }
        }
    });
    ss.setStateValidityChecker([&](const ob::State *st) {
        double p[3] = {0, 0, 0};
        if (car) {
            auto *a = st->as<ob::SE2StateSpace::StateType>();
            p[0] = a->getX(); p[1] = a->getY();
        } else {
            auto *cs = st->as<ob::CompoundState>();
            auto *pv = cs->as<ob::RealVectorStateSpace::StateType>(0)->values;
            auto *vv = cs->as<ob::RealVectorStateSpace::StateType>(1)->values;
            for (int i = 0; i < 3; ++i) {
                p[i] = pv[i];
                if (vv[i] < (double)s["dynamics"]["velocity"][0] || vv[i] > (double)s["dynamics"]["velocity"][1]) return false;
            }
        }
        return position_valid(p);
    });
    const double step = s["collision_step"], duration = s["control_duration"];
    const unsigned steps = (unsigned)std::lround(duration / step);
    si->setPropagationStepSize(step);
    si->setMinMaxControlDuration(steps, steps);

    ob::ScopedState<> start(space), goal(space);
    for (size_t i = 0; i < s["start"].size(); ++i) { start[i] = s["start"][i]; goal[i] = s["goal"]["state"][i]; }
    ss.setStartAndGoalStates(start, goal, s["goal"]["radius"]);
    ss.getProblemDefinition()->setOptimizationObjective(std::make_shared<ob::PathLengthOptimizationObjective>(si));
    auto planner = std::make_shared<oc::SST>(si);
    planner->setSelectionRadius(s["sst"]["selection_radius"]);
    planner->setPruningRadius(s["sst"]["pruning_radius"]);
    planner->setGoalBias(s["sst"]["goal_bias"]);
    ss.setPlanner(planner);
    ss.setup();

    // Plan in short slices (SST continues its tree across solve calls) to time the first
    // solution and read the cost at the checkpoints.
    const double checkpoints[] = {0.5, 1, 2, 5, 10, 20};
    json cost_at = json::array();
    size_t next = 0;
    double first = -1, cost = -1;
    long long first_iterations = -1;
    auto t0 = std::chrono::steady_clock::now();
    auto elapsed = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };
    while (elapsed() < seconds) {
        double slice = std::min(0.05, seconds - elapsed());
        planner->solve(ob::timedPlannerTerminationCondition(slice));
        auto pdef = ss.getProblemDefinition();
        if (pdef->hasExactSolution()) {
            // Sum of metric distances between the states at control boundaries, our J (not
            // asGeometric().length(): that interpolates every propagation step and measures
            // the finer polyline); the problem definition may hold several solutions: keep
            // the best seen.
            const auto &states = pdef->getSolutionPath()->as<oc::PathControl>()->getStates();
            double c = 0;
            for (size_t i = 1; i < states.size(); ++i) c += si->distance(states[i - 1], states[i]);
            cost = cost < 0 ? c : std::min(cost, c);
            if (first < 0) first = elapsed(), first_iterations = g_iterations;
        }
        while (next < 6 && elapsed() >= checkpoints[next]) {
            cost_at.push_back({checkpoints[next], cost < 0 ? json(nullptr) : json(cost)});
            ++next;
        }
    }
    double t = elapsed();
    json out = {{"iterations", g_iterations}, {"seconds", t}, {"iterations_per_second", g_iterations / t},
                {"first_solution_s", first < 0 ? json(nullptr) : json(first)}, {"cost", cost < 0 ? json(nullptr) : json(cost)},
                {"cost_at", cost_at},
                {"first_solution_iterations", first_iterations < 0 ? json(nullptr) : json(first_iterations)}};
    std::cout << out.dump() << std::endl;
    return 0;
}
