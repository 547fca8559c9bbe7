"""The symbolic model: parameters, scenario files and the CasADi equations of motion."""

import vscmg as _root

if getattr(_root, "__file__", None) is None:  # a namespace package: a folder named vscmg shadows the install
    raise ImportError(
        f"'import vscmg' found the folder {', '.join(map(str, _root.__path__))} instead of the vscmg package "
        "(a clone in a folder named 'vscmg', with Python started in its parent folder): start Python in "
        "another folder, or rename the clone's folder")
