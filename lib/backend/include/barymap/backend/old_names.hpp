// Back end: its names from before barymap::backend, kept for one release. A type used by its old
// name (barymap::PoseGraph) warns; define BARYMAP_NO_OLD_NAME_WARNINGS to silence that. The
// functions stay reachable by their old names too, without a warning (an attribute cannot mark a
// using-declaration).
#pragma once

#ifdef BARYMAP_NO_OLD_NAME_WARNINGS
#define BARYMAP_OLD_NAME(name)
#else
#define BARYMAP_OLD_NAME(name) [[deprecated("use barymap::backend::" #name)]]
#endif
