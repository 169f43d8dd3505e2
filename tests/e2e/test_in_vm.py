"""On a host whose kernel has no vcan: run tests/e2e inside the test VM (tools/vcan-vm)."""

from __future__ import annotations

import importlib.util
import os
import sys

import pytest

from .conftest import IN_VM, ROOT, vcan_ready

CI = os.environ.get("CI") == "true"


def _vm_module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("vcan_vm", ROOT / "tools/vcan-vm/vcan_vm.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["vcan_vm"] = module
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(IN_VM, reason="already inside the VM")
def test_e2e_suite_in_the_vm() -> None:
    if vcan_ready() is None:
        pytest.skip("this kernel has vcan: tests/e2e ran natively")
    vm = _vm_module()
    try:
        result = vm.run_in_vm(
            f"{sys.executable} -m pytest -q -p no:cacheprovider tests/e2e/test_vcan.py "
            "tests/e2e/test_vcan_odrive.py tests/e2e/test_vcan_axes.py "
            "tests/e2e/test_vcan_cia402.py tests/e2e/test_vcan_identify.py",
            timeout_s=1800,  # (about 15 minutes on a busy day here: TCG)
            env={"CI": os.environ.get("CI", "")},
        )
    except vm.Unavailable as exc:
        if CI:
            pytest.fail(f"CI=true and the test VM is unavailable: {exc}")
        pytest.skip(f"the test VM is unavailable here: {exc}")
    print(result.output)
    assert result.returncode == 0, result.output + "\n--- console ---\n" + result.console[-3000:]
    assert " passed" in result.output and "skipped" not in result.output
