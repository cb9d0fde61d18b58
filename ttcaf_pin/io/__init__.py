"""What a run writes and shows: output folders, figures, the Meshcat animation.

Nothing is imported here (matplotlib and meshcat load only with the module that
needs them); import the modules:

- :mod:`~ttcaf_pin.io.outputs`: output folders staged and replaced as a set, atomic files;
- :mod:`~ttcaf_pin.io.plotting`: the paper's figures (:func:`~ttcaf_pin.io.plotting.paper_figures`,
  :func:`~ttcaf_pin.io.plotting.compare_figure`, :func:`~ttcaf_pin.io.plotting.save_figures`),
  with :mod:`~ttcaf_pin.io.figure_data` (what they read from a result),
  :mod:`~ttcaf_pin.io.approach_figure` and :mod:`~ttcaf_pin.io.path_figure`;
- :mod:`~ttcaf_pin.io.recording`: the run replayed in Meshcat
  (:func:`~ttcaf_pin.io.recording.record_animation`, :func:`~ttcaf_pin.io.recording.show_live`),
  from :mod:`~ttcaf_pin.io.scene` (with :mod:`~ttcaf_pin.io.scene_geometry` and
  :mod:`~ttcaf_pin.io.surface_drawing`), :mod:`~ttcaf_pin.io.animation_tracks` (its frames
  in array passes) and :mod:`~ttcaf_pin.io.meshcat_offline` (Meshcat without a server).

Library code shows nothing: figures are :class:`matplotlib.figure.Figure` objects
(never ``pyplot``), the animation is an HTML string or file.
"""

__all__: list[str] = []
