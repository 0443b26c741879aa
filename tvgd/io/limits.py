"""Checks a loader makes on a file's declared sizes before it allocates anything.

A small file can declare a huge array: an HDF5 dataset with chunked storage holds only the
chunks written, and a checkpoint's metadata names the network it asks to be built. Loaders
compare what is declared with what is stored, and with sizes no real file of the kind has.
"""

from __future__ import annotations

from .errors import DataFormatError

# an HDF5 dataset larger than this must be backed by data the file really stores
_LARGE = 256 << 20


def check_hdf5_declared(path, name: str, ds) -> None:
    """Refuse a dataset whose declared size is far beyond what the file stores (a chunked dataset
    can declare gigabytes in a few kilobytes: reading it would allocate them all)."""
    declared, stored = int(ds.size) * ds.dtype.itemsize, int(ds.id.get_storage_size())
    if declared > _LARGE and declared > 1000 * max(stored, 1):
        raise DataFormatError(path, f"dataset {name!r} declares shape {ds.shape} ({declared / 2**30:.1f} GiB) but "
                                    f"the file stores {stored} bytes of it: truncated or crafted, not read")
