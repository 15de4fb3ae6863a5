"""Expert studies: task success rate, human preference and the human embodiment score, judged by raters.

    runs --make_study--> DIR/page/ (publish) + DIR/key.json (private)
    raters' answers files --score_study--> per-method SR / preference / human score, agreement, disagreements
    --merge_scores--> a human-scores file (``scores``) read by ``eval --human-scores`` and ``leaderboard build``

Modules: ``layout`` (folder, kinds), ``make`` (anonymised items), ``page`` (the rater's HTML),
``answers`` (checking answer files), ``agreement`` (kappas), ``score`` (the numbers), ``scores``
(the human-scores file format).
"""
