# Runs inside Blender: proves the add-on and its native core work there.
import sys

import reenact.native as native

if not native.available():
    print("reenact: " + native.status())
    sys.exit(1)
residual = native.require().selftest_residual()
print(f"reenact: native core inside Blender: {native.status()}, selftest residual {residual:.2e}")
sys.exit(0 if residual < 1e-9 else 1)
