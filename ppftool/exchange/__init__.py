"""Data exchange with other tools: the file formats an analyzer, MATLAB/Octave and modal-test
software read and write (CSV, ``.mat``, ``.npy``/``.npz``, UFF type 58), and the ``import`` and
``export`` commands' readers and writers built on them. Part of the input/output layer."""
