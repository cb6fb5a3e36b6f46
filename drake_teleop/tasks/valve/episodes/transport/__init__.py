"""A recorded valve episode transported to new layouts of the valve block: the source
episode (:mod:`.source`), the layouts and their sampler (:mod:`.layouts`), the mapping
fitted from the source layout to a new one (:mod:`.mapping`), the rigid per-segment
baseline (:mod:`.rigid`), a transported path executed in physics (:mod:`.execute`), one
(episode, layout, method) run anywhere, a Dask worker included (:mod:`.job`), and all of
them, resumable, in one process or on a cluster (:mod:`.run`)."""
