// The single translation unit that compiles tinygltf (see gltf/tinygltf.h).
#define TINYGLTF_IMPLEMENTATION
#include "tinygltf.h"
