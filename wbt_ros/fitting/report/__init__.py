"""``wbt report``: docs/REPRODUCTION.md, every figure the paper reports beside ours.

``reproduction`` runs what the report needs and writes its files; the prose is
``templates/reproduction.md`` (rendered by ``markdown_template``), filled with the values of
``text`` and the modules it draws on; ``figures`` draws Figs. 5 and 6 (also ``wbt plot``)."""
