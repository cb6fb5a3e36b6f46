"""The options the ``drake-teleop`` subcommands share: number types and the ``--no-limits``
switch (:mod:`.values`), the network options (:mod:`.link`), output folders
(:mod:`.output`), robot choices (:mod:`.robots`) and recording (:mod:`.record`)."""
