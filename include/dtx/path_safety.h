#pragma once
//! \file path_safety.h
//! Checks on the paths a run writes, made before any work starts: no output
//! is an input (or a file an input references) or another output, no path
//! holds control characters, paths a manifest writes stay under its output
//! root, and every output folder can be written.

#include <string>
#include <vector>

namespace dtx {

//! Refuses NUL and other control characters (below 0x20, and 0x7f) in a path:
//! `"victim.txt\u0000.glb"` would pass an extension check and then write
//! `victim.txt`. \throw InputError "<what>: ..."
void check_path_characters(const std::string& path, const std::string& what);

//! The path made absolute, with every existing symlink (folders included)
//! resolved and `.`/`..` removed.
std::string resolved_path(const std::string& path);

//! True when both name the same file: same resolved path, or, when both
//! exist, the same device and inode (hard links, bind mounts).
bool same_file(const std::string& a, const std::string& b);

//! True when `path`, resolved, lies inside the folder `root`, resolved.
bool is_under(const std::string& path, const std::string& root);

//! Files a glTF input loads beside itself (external buffers and images),
//! as paths; empty for other formats or when the file cannot be parsed (the
//! reader reports that later).
std::vector<std::string> referenced_files(const std::string& gltf_path);

//! One path of a run, with its role for messages ("-o", "source", "--fitted").
struct PathRole {
  std::string role, path;
  bool folder = false;  //!< a folder of `frame_*.obj` files (--frames-obj)
};

//! Refuses an output that is one of the inputs or another output (compared
//! as same_file), or, for a frames folder, that would write over an input's
//! or another output's `frame_*.obj` inside it. \throw UsageError naming both
//! roles and paths and saying that --force overrides
void check_outputs(const std::vector<PathRole>& inputs, const std::vector<PathRole>& outputs);

//! Refuses, before the work starts, an output whose folder (or nearest
//! existing ancestor, for folders still to be made) cannot be written.
//! Devices, FIFOs and existing symlinks are checked for their target.
//! \throw WriteError naming the final path and the system's reason
void check_writable(const std::string& path);

}  // namespace dtx
