"""Start-up of every Python process of a grading child (the child and its Jupyter kernel).

otter imports nbformat, which imports jsonschema, which imports ``rfc3987_syntax`` if it
is installed, only to check the "iri" string format; that package builds a parser at
import time, seconds of CPU per process. No grading step checks that format, so the
children skip it (jsonschema treats the package as absent).
"""

import sys

sys.modules.setdefault("rfc3987_syntax", None)
