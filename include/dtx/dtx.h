#pragma once
//! \file dtx.h
//! Umbrella header: the whole public API of the dtx library (dtx::dtx).
//! Stages in data-flow order read -> prepare -> sample -> correspond ->
//! transfer -> write, then preview and batch (which assembles them); see
//! docs/architecture.md. The include check (tests/check_includes.py) keeps
//! this list complete. Stage code includes the headers it needs, never this.

// core: the shared types and utilities
#include "dtx/atomic_file.h"
#include "dtx/correspondence.h"
#include "dtx/diagnostics.h"
#include "dtx/error.h"
#include "dtx/hash.h"
#include "dtx/mesh.h"
#include "dtx/parallel.h"
#include "dtx/path_safety.h"
#include "dtx/scratch_file.h"
#include "dtx/union_find.h"
#include "dtx/version.h"

// the stages
#include "dtx/asset.h"
#include "dtx/read.h"
#include "dtx/prepare.h"
#include "dtx/sample.h"
#include "dtx/correspond.h"
#include "dtx/correspondence_cache.h"
#include "dtx/markers.h"
#include "dtx/transfer.h"
#include "dtx/write.h"
#include "dtx/preview.h"
#include "dtx/side.h"
#include "dtx/pipeline.h"
#include "dtx/options.h"
#include "dtx/batch.h"
#include "dtx/editor.h"
