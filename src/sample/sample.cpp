#include <algorithm>
#include <cmath>

#include "dtx/error.h"
#include "dtx/sample.h"
#include "channel.h"
#include "poser.h"

namespace dtx {

namespace {

const char* path_name(AnimPath p) {
  switch (p) {
    case AnimPath::Translation: return "translation";
    case AnimPath::Rotation: return "rotation";
    case AnimPath::Scale: return "scale";
    case AnimPath::Weights: return "weights";
  }
  return "?";
}

// Drops keys that single precision (glTF key times are float32) cannot tell
// from the key before, keeping the last key exactly: what remains is strictly
// increasing as float32 too.
void merge_float_keys(std::vector<double>& times) {
  if (times.size() < 2) return;
  const double end = times.back();
  std::vector<double> out;
  out.reserve(times.size());
  for (std::size_t i = 0; i + 1 < times.size(); ++i)
    if (out.empty() || static_cast<float>(times[i]) > static_cast<float>(out.back())) out.push_back(times[i]);
  while (!out.empty() && !(static_cast<float>(end) > static_cast<float>(out.back()))) out.pop_back();
  out.push_back(end);
  times = std::move(out);
}

std::vector<double> clip_times(const std::string& label, const std::vector<const Channel*>& channels, double fps) {
  std::vector<double> times;
  if (channels.empty()) return {0.0};
  double start = INFINITY, end = -INFINITY;
  for (const Channel* c : channels) {
    start = std::min(start, c->input.front());
    end = std::max(end, c->input.back());
  }
  if (fps > 0) {
    if ((end - start) * fps > 1e7)
      throw UsageError(label + ": " + std::to_string((end - start) * fps) + " frames at " + std::to_string(fps) +
                       " fps; give a lower --fps");
    // Uniform steps, then the end key itself; steps that float32 cannot tell
    // from a neighbour (the end included) are merged below.
    for (long i = 0;; ++i) {
      const double t = start + static_cast<double>(i) / fps;
      if (t >= end) break;
      times.push_back(t);
    }
    times.push_back(end);
  } else {
    for (const Channel* c : channels) times.insert(times.end(), c->input.begin(), c->input.end());
    std::sort(times.begin(), times.end());
    times.erase(std::unique(times.begin(), times.end()), times.end());
  }
  merge_float_keys(times);
  return times;
}

std::string animation_label(const std::string& where, const Asset& asset, int a) {
  const Animation& anim = asset.animations[a];
  return where + ": animation " + std::to_string(a) + (anim.name.empty() ? std::string() : " '" + anim.name + "'");
}

// The channels of animation a that sampling uses (the others warned about).
std::vector<const Channel*> usable_channels(const Asset& asset, int a, const std::string& label,
                                            const std::vector<NodeState>& rest, Diagnostics& diag) {
  const Animation& anim = asset.animations[a];
  std::vector<const Channel*> channels;
  for (std::size_t ci = 0; ci < anim.channels.size(); ++ci) {
    const Channel& c = anim.channels[ci];
    const std::string what = label + " channel " + std::to_string(ci) + " (" + path_name(c.path) + ")";
    if (c.node < 0 || c.node >= static_cast<int>(asset.nodes.size())) {
      diag.warn(what + ": targets node " + std::to_string(c.node) + ", which does not exist; ignored");
      continue;
    }
    if (const std::string problem = channel_problem(c); !problem.empty()) {
      diag.warn(what + ": " + problem + "; ignored");
      continue;
    }
    if (c.path != AnimPath::Weights && asset.nodes[c.node].matrix) {
      diag.warn(what + ": node " + std::to_string(c.node) + " has a matrix, which glTF forbids animating; ignored");
      continue;
    }
    if (c.path == AnimPath::Weights && c.output.cols() != static_cast<Eigen::Index>(rest[c.node].weights.size()))
      diag.warn(what + ": " + std::to_string(c.output.cols()) + " weights per key for " +
                std::to_string(rest[c.node].weights.size()) + " morph targets; extra values ignored");
    channels.push_back(&c);
  }
  if (channels.empty()) diag.warn(label + ": no usable channels; sampled as one rest frame");

  return channels;
}

}  // namespace

struct ClipSampler::Impl {
  Impl(const Asset& asset, const SceneMesh& scene) : poser(asset, scene), rest(rest_state(asset)) {}
  Poser poser;
  std::vector<NodeState> rest;
  std::vector<const Channel*> channels;
};

ClipSampler::ClipSampler(const Asset& asset, const SceneMesh& scene, int a, const SampleOptions& options,
                         Diagnostics& diag) {
  const std::string where = asset.path.empty() ? std::string("sample_animations") : asset.path;
  if (!(options.fps >= 0) || !std::isfinite(options.fps))
    throw UsageError("sample_animations: fps must be a finite number >= 0 (got " + std::to_string(options.fps) + ")");
  if (a < 0 || a >= static_cast<int>(asset.animations.size()))
    throw UsageError(where + ": no animation " + std::to_string(a) + " (the file has " +
                     std::to_string(asset.animations.size()) + ")");
  impl_ = std::make_unique<Impl>(asset, scene);
  const Animation& anim = asset.animations[a];
  const std::string label = animation_label(where, asset, a);
  impl_->channels = usable_channels(asset, a, label, impl_->rest, diag);
  name_ = anim.name.empty() ? "animation_" + std::to_string(a) : anim.name;
  animation_ = a;
  times_ = clip_times(label, impl_->channels, options.fps);
}

ClipSampler::~ClipSampler() = default;
ClipSampler::ClipSampler(ClipSampler&&) noexcept = default;

void ClipSampler::sample(std::size_t first, std::vector<Points>& out) const {
  // Every frame sets the same fields (the channels'), so carrying the state
  // over from the frame before equals starting from rest: a frame does not
  // depend on the block it is sampled in.
  std::vector<NodeState> state = impl_->rest;
  for (std::size_t i = 0; i < out.size(); ++i) {
    Diagnostics::check_interrupt();
    const double t = times_.at(first + i);
    for (const Channel* c : impl_->channels) {
      const Eigen::VectorXd v = evaluate_channel(*c, t);
      NodeState& s = state[c->node];
      switch (c->path) {
        case AnimPath::Translation: s.translation = v.head<3>(); break;
        case AnimPath::Scale: s.scale = v.head<3>(); break;
        case AnimPath::Rotation: s.rotation = Eigen::Quaterniond(v[3], v[0], v[1], v[2]); break;
        case AnimPath::Weights:
          for (std::size_t k = 0; k < s.weights.size() && k < static_cast<std::size_t>(v.size()); ++k)
            s.weights[k] = v[k];
          break;
      }
    }
    impl_->poser.pose(state, out[i]);
  }
}

std::vector<Clip> sample_animations(const Asset& asset, const SceneMesh& scene, const std::vector<int>& animations,
                                    const SampleOptions& options, Diagnostics& diag) {
  std::vector<Clip> clips;
  clips.reserve(animations.size());
  for (int a : animations) {
    const ClipSampler sampler(asset, scene, a, options, diag);
    Clip clip;
    clip.name = sampler.name();
    clip.animation = a;
    clip.times = sampler.times();
    clip.frames.reserve(clip.times.size());
    std::vector<Points> block;
    for (std::size_t f = 0; f < clip.times.size(); f += block.size()) {
      block.resize(std::min<std::size_t>(64, clip.times.size() - f));
      sampler.sample(f, block);
      for (Points& p : block) clip.frames.push_back(std::move(p));
      diag.progress("sample", static_cast<long>(f + block.size()), static_cast<long>(clip.times.size()));
    }
    clips.push_back(std::move(clip));
  }
  return clips;
}

std::vector<double> sample_times(const Asset& asset, int animation, const SampleOptions& options) {
  const std::string where = asset.path.empty() ? std::string("sample_times") : asset.path;
  if (!(options.fps >= 0) || !std::isfinite(options.fps))
    throw UsageError("sample_times: fps must be a finite number >= 0 (got " + std::to_string(options.fps) + ")");
  if (animation < 0 || animation >= static_cast<int>(asset.animations.size()))
    throw UsageError(where + ": no animation " + std::to_string(animation) + " (the file has " +
                     std::to_string(asset.animations.size()) + ")");
  Diagnostics quiet;  // sample_animations reports the skipped channels
  const std::string label = animation_label(where, asset, animation);
  return clip_times(label, usable_channels(asset, animation, label, rest_state(asset), quiet), options.fps);
}

Points pose_with_weights(const Asset& asset, const SceneMesh& scene, const std::map<int, std::vector<double>>& weights) {
  const Poser poser(asset, scene);
  std::vector<NodeState> state = rest_state(asset);
  for (std::size_t i = 0; i < asset.nodes.size(); ++i) {
    NodeState& s = state[i];
    std::fill(s.weights.begin(), s.weights.end(), 0.0);
    const auto it = weights.find(asset.nodes[i].mesh);
    if (asset.nodes[i].mesh < 0 || it == weights.end()) continue;
    for (std::size_t k = 0; k < s.weights.size() && k < it->second.size(); ++k) s.weights[k] = it->second[k];
  }
  Points out;
  poser.pose(state, out);
  return out;
}

}  // namespace dtx
