// The single translation unit that compiles tinygltf (see read/tinygltf.h).
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf.h"
