"""The commands of ``stylize``, one module each: every one registers its parser
(``register(subparsers)``) and is found by its file name (:mod:`stylize.cli.command_line`);
``_common`` holds what they share.
"""

__all__ = ["bench", "compare", "doctor", "evaluate", "gallery", "info", "mesh", "photo",
           "presets", "serve", "texture", "video"]
