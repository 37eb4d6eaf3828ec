#pragma once
// Recording episodes as trajectories, and generating whole datasets (data/dataset.h).
//
// A dataset of `episodes` episodes of the scripted expert (epsilon-random actions) is a pure
// function of (env, knobs, seed, episodes, epsilon, sticky_p, sticky_mean, test_fraction,
// ground_truth, store_render); the number of threads only changes the speed. Episode i is
// played with seed episode_seed(seed, i) and the expert's own streams
// (ExpertPolicy(epsilon, seed, {sticky_p, sticky_mean}), policy.h). With sticky_p > 0 the
// manifest's generator entry and the file attributes record sticky_p and sticky_mean; with 0
// the output is what it was before the option existed.
// round(episodes * test_fraction) episodes (at least 1 when test_fraction > 0 and there are
// >= 2 episodes), chosen by a seeded shuffle, form the test split; the rest train. Files:
// train-00000.hdf5, train-00001.hdf5, ... and test-00000.hdf5, ..., episodes_per_file
// trajectories each (demo1..demoK, episodes in increasing order), then dataset.json.
// min_return (as the paper's "episodes kept only if their return passes a threshold"): an
// episode whose return is below it is dropped and the next episode number is played instead,
// in order, so the result is still independent of the threads. The group attribute `episode`
// is the episode number actually played (replay: episode_seed(seed, episode)).
#include <cstdint>
#include <functional>
#include <string>

#include "data/trajectory.h"
#include "envs/env.h"
#include "envs/policy.h"
#include "envs/return_levels.h"

namespace laof::envs {

// Plays one episode (reset(episode_seed), then `policy` until done) and records it:
// obs[t] = o_t, ta / actions[t] = a_t (as applied), rewards[t] = r_t, done[t] = (t == T-1),
// ep_returns = the return on every step; with ground truth on, gt_mask[t] = the agent's mask
// in o_t and gt_flow[t] = the flow o_t -> o_t+1, zero for t = T-1 (trajectory.h);
// store_render also keeps the render-size frames (obs_render). Group attributes: episode_seed,
// success, render_scale, instruction (reach).
data::Trajectory record_episode(Env& env, Policy& policy, uint64_t episode_seed,
                                bool store_render = false);

uint64_t episode_seed(uint64_t seed, int64_t episode);

// Plays a recorded trajectory again: reset(its episode_seed attribute), then its stored
// actions. `env` may differ in render_scale / obs_size (e.g. to get 256 px frames and flow for
// a 64 px dataset) but must have the knobs that change the game (distractors, speeds,
// max_steps ...). Throws std::runtime_error if the trajectory has no episode_seed or the
// replay diverges (another length, other rewards; with the same obs_size and render_scale:
// other frames).
data::Trajectory replay_episode(Env& env, const data::Trajectory& recorded,
                                bool store_render = false);

struct GenerateOptions {
  std::string env = "fish";
  Knobs knobs;
  int episodes = 16;
  uint64_t seed = 0;
  std::string out_dir;
  double test_fraction = 0.1;
  double epsilon = 0.1;    // the expert's random-action probability
  double sticky_p = 0;     // sticky random actions (policy.h StickyRandom): 0 = off
  double sticky_mean = 8;  // their mean hold, steps
  int threads = 1;
  int episodes_per_file = 32;
  bool ground_truth = true;      // write gt_mask and gt_flow
  bool store_render = false;     // write obs_render (render_scale > 1)
  bool overwrite = false;        // replace an existing dataset in out_dir
  int level_episodes = 32;       // episodes to measure random / expert levels (0: skip)
  double min_return = -1e300;    // keep only episodes with at least this return
  int max_attempts_factor = 50;  // give up after episodes * this many episodes were played
  int gzip_level = 4;
  // Optional: episodes recorded elsewhere (the service's workers record them in parallel).
  // Called with an episode number, possibly from several threads at once; returns true with
  // the trajectory record_episode would give for it, or false to play the episode here.
  std::function<bool(int64_t episode, data::Trajectory& out)> recorded;
};

struct GenerateProgress {
  int episodes_done = 0, episodes_total = 0;
  int64_t frames = 0;
  double seconds = 0;
  const char* phase = "";  // "episodes" or "levels"
};

struct GenerateSummary {
  int episodes = 0, train_episodes = 0, test_episodes = 0, files = 0;
  int64_t played =
      0;  // episode numbers used: the last kept one + 1 (> episodes when some were dropped)
  int64_t frames = 0;
  double seconds = 0;          // all of it
  double episode_seconds = 0;  // playing, recording and writing the episodes (no levels)
  double mean_return = 0;      // of the generated episodes
  ReturnLevels levels;
};

GenerateSummary generate_dataset(const GenerateOptions& o,
                                 const std::function<void(const GenerateProgress&)>& progress = {});

}  // namespace laof::envs
