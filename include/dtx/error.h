#pragma once
//! \file error.h
//! Typed exceptions thrown by the dtx library. Messages name the input and
//! what is wrong with it; the CLI maps each kind to its own exit code.

#include <stdexcept>
#include <string>

namespace dtx {

//! Failure kinds, with the process exit code the CLI uses for each.
enum class ErrorKind : int {
  Usage = 2,           //!< bad command line or option combination
  Input = 3,           //!< unreadable or malformed input file
  Unsupported = 4,     //!< valid input using a feature dtx does not support
  Correspondence = 5,  //!< markers or correspondence unusable
  Solver = 6,          //!< sparse factorization or solve failed
  Write = 7,           //!< output could not be written
  Interrupted = 8,     //!< SIGINT/SIGTERM received
  Quality = 10,        //!< result below a quality limit the caller set (--max-fit-distance, --max-folds)
  Resource = 11,       //!< the work needs more memory than the budget (or the system) allows
};

//! Base class of every dtx exception.
class Error : public std::runtime_error {
 public:
  Error(ErrorKind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  ErrorKind kind() const noexcept { return kind_; }

 private:
  ErrorKind kind_;
};

class UsageError : public Error {
 public:
  explicit UsageError(const std::string& m) : Error(ErrorKind::Usage, m) {}
};
//! Malformed or unreadable input; the message starts with the file name.
class InputError : public Error {
 public:
  explicit InputError(const std::string& m) : Error(ErrorKind::Input, m) {}
};
class UnsupportedError : public Error {
 public:
  explicit UnsupportedError(const std::string& m) : Error(ErrorKind::Unsupported, m) {}
};
class CorrespondenceError : public Error {
 public:
  explicit CorrespondenceError(const std::string& m) : Error(ErrorKind::Correspondence, m) {}
};
class SolverError : public Error {
 public:
  explicit SolverError(const std::string& m) : Error(ErrorKind::Solver, m) {}
};
class WriteError : public Error {
 public:
  explicit WriteError(const std::string& m) : Error(ErrorKind::Write, m) {}
};
class InterruptedError : public Error {
 public:
  explicit InterruptedError(const std::string& m) : Error(ErrorKind::Interrupted, m) {}
};

//! The run worked but its result fails a quality limit the caller set.
class QualityError : public Error {
 public:
  explicit QualityError(const std::string& m) : Error(ErrorKind::Quality, m) {}
};

//! The work would need more memory than allowed; the message names the input
//! and the amount.
class ResourceError : public Error {
 public:
  explicit ResourceError(const std::string& m) : Error(ErrorKind::Resource, m) {}
};

//! Short stable name of an error kind ("input", "solver", ...), used in reports.
const char* error_kind_name(ErrorKind kind) noexcept;

}  // namespace dtx
