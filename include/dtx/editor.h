#pragma once
//! \file editor.h
//! The browser marker editor behind `dtx markers edit` (docs/markers.md): a
//! small HTTP server on 127.0.0.1 that serves the page (embedded in the
//! library, three.js included) and a JSON/binary API over two welded rest
//! meshes: the meshes, the symmetry planes, the markers given at start, the
//! correspondence fit with the markers check's figures, an atomic save of
//! position markers, and "done".
//!
//! Every request must carry the session's token (`?token=` or the
//! `X-Dtx-Token` header) and a Host header naming the server's own address
//! (127.0.0.1:PORT or localhost:PORT, against DNS rebinding); otherwise 403.
//!
//! \code
//! dtx::MarkerEditor editor(src.welded, tgt.welded, initial, settings);
//! editor.start();             // binds; url() is valid from here
//! std::cout << editor.url() << "\n";
//! editor.wait();              // until the page posts /api/done or stop()
//! \endcode

#include <memory>
#include <string>
#include <vector>

#include "dtx/markers.h"
#include "dtx/prepare.h"

namespace dtx {

struct EditorSettings {
  std::string source, target;  //!< file names, shown on the page
  std::string output;          //!< markers JSON that "save" writes (atomically)
  int port = 0;                //!< 0: a free port chosen by the OS
};

//! A marker pair as the editor holds it: welded vertex indices and a label.
struct EditorPair {
  int source = -1, target = -1;
  std::string name;
};

//! The editor's pairs for markers read from a file (marker_vertices, names
//! kept). \throw CorrespondenceError naming the file
std::vector<EditorPair> editor_pairs(const MarkerFile& markers, const WeldedMesh& source, const WeldedMesh& target);

//! Position markers (world rest frame, welded vertex positions) for pairs.
//! \throw CorrespondenceError when a pair's vertex is out of range
MarkerFile pairs_to_markers(const std::vector<EditorPair>& pairs, const WeldedMesh& source, const WeldedMesh& target,
                            const std::string& name);

//! A hex string of `bytes` random bytes from the OS (getrandom).
//! \throw ResourceError when the OS gives none
std::string random_token(int bytes = 16);

class MarkerEditor {
 public:
  MarkerEditor(WeldedMesh source, WeldedMesh target, std::vector<EditorPair> initial, EditorSettings settings);
  ~MarkerEditor();
  MarkerEditor(const MarkerEditor&) = delete;
  MarkerEditor& operator=(const MarkerEditor&) = delete;

  //! Binds 127.0.0.1 (settings.port, or a free port) and serves on a thread.
  //! \throw UsageError when the port cannot be bound
  void start();
  //! Blocks until the page posts /api/done or stop() is called.
  void wait();
  //! Stops serving (from any thread); wait() returns.
  void stop();
  //! True once the page posted /api/done.
  bool done() const;
  int port() const;
  const std::string& token() const;
  //! http://127.0.0.1:PORT/?token=TOKEN
  std::string url() const;
  //! Number of successful saves so far.
  int saves() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dtx
