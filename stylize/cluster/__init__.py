"""``stylize photo --ray`` and ``stylize video --ray``: jobs spread over the workers of a Ray
cluster, each worker running the same public job functions as the command line
(:func:`stylize.photo.jobs.stylize_photo_file`, :class:`stylize.video.pipeline.ClipStylizer`).

- :mod:`.pool`: joining the cluster, the pool of worker actors, the manifest that
  ``--resume`` reads;
- :mod:`.photo`: photo batches, a few files at a time per worker;
- :mod:`.video`: a clip cut into chunks, each stylized by a worker, then joined;
- :mod:`.chunks`: how a clip is cut (plain Python, no Ray).

Ray is an optional extra (``pip install 'stylize[cluster]'``): only :mod:`.pool` imports it
(the jobs through it), and only ``--ray`` imports them. Import the modules themselves: this
package loads nothing on its own.
"""

__all__ = ["chunks", "photo", "pool", "video"]
