#pragma once
// The effective registration options as JSON (written under "options" in
// REG.json; pipeline/register_io.h).

#include "core/json_io.h"
#include "register/options.h"

namespace geoalign {

// The full effective options: every field, the nested stages' as objects.
Json RegisterOptionsToJson(const RegisterOptions& options);

}  // namespace geoalign
