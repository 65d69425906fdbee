"""gazeiga: character gaze behaviour tuned by an interactive genetic algorithm (Mori, Toyama, Shoji).

Importing the package never imports OpenGL; only `gazeiga.render` does, lazily.
"""

__version__ = "0.1.0"
