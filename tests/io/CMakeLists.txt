# Mesh import (OpenMesh readers behind our own importer) and mesh diagnostics.
quadvis_add_test(import_test import_test.cpp)
