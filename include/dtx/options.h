#pragma once
//! \file options.h
//! The options of a retarget job, in one table. The `dtx retarget` (and
//! `dtx convert`) flags, the batch manifest's keys, the per-option checks,
//! the manifest schema's options (schemas/manifest.schema.json, kept equal
//! by a test) and the batch job hash are all made from it: adding an option
//! is a field in RetargetSettings and a row in retarget_options()
//! (src/batch/options.cpp). Relations between options (--fitted goes with
//! --markers, ...) are checked by validate() (dtx/pipeline.h).
//!
//! Run-level flags that are no job option (`--force`, `--max-memory`,
//! `--report`) stay with the commands that have them.

#include <string>
#include <variant>
#include <vector>

#include "dtx/pipeline.h"

namespace dtx {

enum class OptionType {
  Path,     //!< a file or folder; in a manifest relative to the manifest's folder
  Paths,    //!< files in order; in a manifest a string or an array, glob patterns expanded
  Strings,  //!< names or indices (repeatable flag; in a manifest a string, an integer or an array)
  Number,   //!< a real >= OptionSpec::minimum
  Integer,  //!< an integer >= OptionSpec::minimum
  Flag,     //!< on when given (in a manifest true or false)
  Choice,   //!< one of OptionSpec::choices (an enum in RetargetSettings)
};

//! What of an option enters the batch job hash: a change of it makes
//! `dtx batch --resume` run the job again.
enum class HashRole {
  None,      //!< changes neither the output's content nor its name (e.g. a quality gate)
  Value,     //!< the value
  Content,   //!< the content hash of the file(s) it names ("missing" when absent)
  FileName,  //!< the file name without its folder (the output)
};

//! The RetargetSettings member an option sets.
using OptionField =
    std::variant<std::string RetargetSettings::*, std::vector<std::string> RetargetSettings::*,
                 double RetargetSettings::*, int RetargetSettings::*, bool RetargetSettings::*,
                 OutputMode RetargetSettings::*, Interpolation RetargetSettings::*, Orientation RetargetSettings::*>;

//! One option: a row of the table.
struct OptionSpec {
  std::string key;    //!< manifest key, and the flag without dashes ("max-error")
  std::string flag;   //!< command-line names ("--max-error", "-o,--output"), or a positional's ("SOURCE")
  OptionType type = OptionType::Path;
  OptionField field;
  std::string help;
  std::vector<std::string> choices{};  //!< Choice: the names, in the order of the enum's values
  std::vector<std::string> extensions{};  //!< Path: the file must end in one of these (lower case, no dot); empty = any
  double minimum = 0;                //!< Number, Integer: smallest value (the default may be below: "no limit")
  bool required = false;             //!< every job needs it (SOURCE, TARGET, -o)
  HashRole hash = HashRole::None;
  bool convert = false;              //!< `dtx convert` has it too (it sets the source only; TARGET is the source)
};

//! The table, in the order `dtx retarget --help` lists the options.
const std::vector<OptionSpec>& retarget_options();

//! The row of a manifest key; nullptr when there is none.
const OptionSpec* find_option(const std::string& key);

//! The first of the spec's flag names ("-o" of "-o,--output"): how messages name it.
std::string option_name(const OptionSpec& spec);

//! Choice options: the name of the current value ("" when the enum holds a
//! value that is no choice, e.g. Interpolation::CubicSpline).
std::string choice_name(const RetargetSettings& settings, const OptionSpec& spec);
//! Choice options: sets the value by name. \throw UsageError naming the option and the choices
void set_choice(RetargetSettings& settings, const OptionSpec& spec, const std::string& name);

//! Checks each option's value on its own: numbers at least their minimum
//! (or left at their default), choices among the choices, no control
//! characters in paths, the extensions a path needs. \throw UsageError naming the option
void check_option_values(const RetargetSettings& settings);

//! The JSON Schema of a manifest's options object, made from the table
//! (`$defs/options` of schemas/manifest.schema.json, compact JSON).
std::string manifest_options_schema();

}  // namespace dtx
