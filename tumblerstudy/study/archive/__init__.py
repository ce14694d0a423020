"""The archive: its CF layout, the streaming writer, and reading archives back.

Layout (one netCDF4 file per study; details and the reasons in ``docs/archive.md``)
    * **Coordinates.**  Every parameter the study file names is a *dimension
      coordinate* (float64, ``units``, ``long_name``, no ``_FillValue``), also when it
      holds a single value (size-1 dimension), so archives of one study family
      concatenate and ``combine_by_coords``.  With ``[[cases]]`` the dimension is
      ``case`` (int32) and the parameters are auxiliary coordinates along it.
      Swept knobs and method settings (``periods = [100, 200]``, ``dt = [...]``) are
      dimension coordinates named after the knob.  Extra dimensions (``tracer`` ...)
      carry the output's coordinates, integers as int32.
    * **Encoding**: one policy for every variable (:mod:`.encoding`): CF-1.8 types only
      (wide integers as int32, range-checked; bool as int8 flags), string labels as char
      arrays (``coord`` = ``x y z`` in every output), flags on every category code, no
      ``units`` for dimensionless values.
    * **Data variables** carry the sweep dimensions, the parameter dimensions they
      depend on (order ``eps_z, eps_x, theta_z, theta_x, rbar``) and their extra
      dimensions; attributes ``long_name`` (a few words), ``description``, ``units``
      (where dimensional), ``output``,
      ``output_knobs`` (JSON), ``ancillary_variables`` (the output's status and error
      code).  Floating variables are NaN where their point failed.
    * **Bookkeeping per output** ``NAME``: ``NAME_status`` (int8; CF ``flag_values``
      ``-1 0 1`` = ``not_computed done failed``) and ``NAME_error`` (int32 code, 0 = no
      error, else a hash of the text, the same in every archive) whose attribute
      ``error_table`` (JSON) maps codes to texts.  :func:`error_text` turns them back
      into strings; no vlen strings anywhere.
    * **Storage.**  Every data variable is chunked (chunks of about 1 MiB, whole
      extra dimensions first: one grid point's record is one read) with fletcher32
      checksums (a damaged chunk fails to read instead of returning garbage; resume
      relies on it); integer variables are zlib level 1 + shuffle compressed, floating
      ones only under ``[run] compression = "zlib"`` (:func:`~.layout._compress`).  The variables of a *split* output
      (its points computed in parts along ``split_dim``, :func:`~..plan.part_layout`)
      are chunked along that dim by a length that divides the part length (each part
      writes whole chunks), balanced between reading one element's record and one
      record entry across elements; ``NAME_part_status`` (int8, over the grid dims and
      ``NAME_part``) records each part (status after its data), ``NAME_part`` holds the
      first index of each part.
    * **Global attributes**: ``Conventions``, ``title``, ``history``, ``source``,
      ``references``, versions and the package commit (from the package's own
      metadata), the study text and fingerprints, the method, the outputs, the run
      times, ``host``, ``scheduler`` and the run counts (int32).

Writing (:class:`ArchiveWriter`)
    The variables are created up front in a work file; the client writes each
    finished task into its region (status last, after the data are synced), and
    renames the work file over the target when every point has a status.  See
    :mod:`tumblerstudy.study.store` for resume, locking and atomic completion.

Modules: :mod:`.encoding` (the encoding policy), :mod:`.layout` (dimensions,
coordinates, variables, chunking), :mod:`.writer`
(the work file), :mod:`.resume` (what a work file or old archive already holds),
:mod:`.regions` (hyperslabs and bounded block reads), :mod:`.provenance` (the global
attributes) and :mod:`.reading` (:func:`open_archive`, :func:`open_family`, ``info``).
"""

from .encoding import COORD_LABELS, EncodingError
from .layout import (CF_CRITERIA, CHUNK_BYTES, PERIOD_COORDS, STATUS_FLAGS, STATUS_MEANINGS,
                     ZLIB_MIN_RECORD, Layout, cf_attr, chunk_shape, same_layout)
from .provenance import REFERENCES, global_attrs, package_commit, package_version, versions
from .reading import (combine_attrs, combined_error, combined_status, describe_archive,
                      error_text, open_archive, open_family, outputs_of)
from .regions import CHUNK_CACHE_BYTES, READ_BLOCK_BYTES, runs, slabs
from .writer import MAX_MESSAGE_CHARS, MAX_MESSAGES, ArchiveWriter, error_code

__all__ = ["ArchiveWriter", "Layout", "same_layout", "global_attrs", "open_archive", "open_family",
           "combine_attrs", "combined_status", "combined_error", "error_text", "outputs_of",
           "describe_archive", "error_code", "package_version", "package_commit", "versions",
           "CF_CRITERIA", "CHUNK_BYTES", "CHUNK_CACHE_BYTES", "READ_BLOCK_BYTES", "STATUS_FLAGS",
           "STATUS_MEANINGS", "ZLIB_MIN_RECORD", "REFERENCES", "MAX_MESSAGES",
           "MAX_MESSAGE_CHARS", "cf_attr", "chunk_shape", "slabs", "runs", "COORD_LABELS",
           "EncodingError", "PERIOD_COORDS"]
