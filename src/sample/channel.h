#pragma once
// Internal: evaluation of one glTF animation channel at a time.

#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "dtx/asset.h"

namespace dtx {

//! Columns a channel's output must have for its path (0 for weights: any).
int channel_width(AnimPath path);

//! Empty if the channel is well formed, else what is wrong with it.
std::string channel_problem(const Channel& channel);

//! The channel's value at time t (clamped to its key range): 3 values for
//! translation/scale, a unit quaternion (x, y, z, w) for rotation, one weight
//! per morph target for weights. \pre channel_problem(channel).empty()
Eigen::VectorXd evaluate_channel(const Channel& channel, double t);

//! Spherical interpolation along the shorter arc (q and -q are one rotation).
Eigen::Quaterniond slerp_shortest(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b, double s);

}  // namespace dtx
