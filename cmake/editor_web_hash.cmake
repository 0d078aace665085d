# cmake -DOUT=FILE -DFILES="a;b;..." -P editor_web_hash.cmake
# Writes a header defining DTX_EDITOR_WEB_HASH, the SHA-256 of the editor's web
# files. src/editor/editor_assets.cpp includes it: its object embeds those
# files with .incbin, which ccache cannot see, so the hash in the preprocessed
# source is what makes a changed page miss the cache. Rewritten only when it
# changes.
set(_all "")
foreach(f ${FILES})
  file(SHA256 ${f} _h)
  string(APPEND _all "${_h}")
endforeach()
string(SHA256 _hash "${_all}")
set(_text "#pragma once\n#define DTX_EDITOR_WEB_HASH \"${_hash}\"\n")
if(EXISTS ${OUT})
  file(READ ${OUT} _old)
  if(_old STREQUAL _text)
    return()
  endif()
endif()
file(WRITE ${OUT} "${_text}")
