PRAGMA foreign_keys=OFF;
BEGIN TRANSACTION;
CREATE TABLE server_config (
	"key" VARCHAR(64) NOT NULL, 
	value TEXT NOT NULL, 
	PRIMARY KEY ("key")
);
INSERT INTO server_config VALUES('demo_created','1');
CREATE TABLE studies (
	id INTEGER NOT NULL, 
	slug VARCHAR(64) NOT NULL, 
	title VARCHAR(200) NOT NULL, 
	protocol_toml TEXT NOT NULL, 
	protocol JSON NOT NULL, 
	created_at DATETIME NOT NULL, 
	PRIMARY KEY (id), 
	UNIQUE (slug)
);
INSERT INTO studies VALUES(1,'demo','vsearch demo: find the red targets',replace('# The demo study that every new server creates on first start: try the whole\n# participant flow in a few minutes. Practice uses training levels, trials the\n# held-out test levels (the first three of the fixed test set).\nslug = "demo"\ntitle = "vsearch demo: find the red targets"\nenv = "gaussian"\nn_examples = 3\nvisited_aid = false\ncompletion_code = "VSDEMO"\n\nconsent_html = """\n<p>This is a demonstration of a visual-search study. You will look for small red\nsquares in a scene that you only ever see one small window at a time.</p>\n<p>We record your key presses, their timing, and whether this page has focus.\nNo personal data is collected beyond the participant id in the link.\nYou can stop at any time by closing the page.</p>\n"""\n\ninstructions_html = """\n<p>The scene is a grid of 10 × 10 cells. You see one cell at a time.\nThree red squares (targets) are hidden in the scene. Targets are more likely\nwhere the scene is <b>bluer</b>.</p>\n<p>Move with the <b>arrow keys</b> or <b>W A S D</b>. When a target is in your\nview, press <b>Space</b> to mark it as found. Every key press counts as a step:\ntry to find all three targets in as few steps as you can.</p>\n<p>Below are full example scenes with their targets marked.</p>\n"""\n\n[practice]\nlevels = [11, 12]\nrandomise = false\n\n[trials]\nlevels = [1000000000, 1000000001, 1000000002]\nrandomise = true\n\n[[questionnaire]]\nid = "difficulty"\ntext = "How difficult was the task?"\nkind = "likert"\noptions = ["1 very easy", "2", "3", "4", "5 very hard"]\n\n[[questionnaire]]\nid = "strategy"\ntext = "In a sentence or two: how did you decide where to look?"\nkind = "text"\n','\n',char(10)),'{"slug": "demo", "title": "vsearch demo: find the red targets", "env": "gaussian", "grid": [10, 10], "practice_levels": [11, 12], "trial_levels": [1000000000, 1000000001, 1000000002], "example_levels": [500000, 500001, 500002], "randomise_practice": false, "randomise_trials": true, "visited_aid": false, "completion_code": "VSDEMO", "redirect_url": null, "consent_html": "<p>This is a demonstration of a visual-search study. You will look for small red\nsquares in a scene that you only ever see one small window at a time.</p>\n<p>We record your key presses, their timing, and whether this page has focus.\nNo personal data is collected beyond the participant id in the link.\nYou can stop at any time by closing the page.</p>\n", "instructions_html": "<p>The scene is a grid of 10 \u00d7 10 cells. You see one cell at a time.\nThree red squares (targets) are hidden in the scene. Targets are more likely\nwhere the scene is <b>bluer</b>.</p>\n<p>Move with the <b>arrow keys</b> or <b>W A S D</b>. When a target is in your\nview, press <b>Space</b> to mark it as found. Every key press counts as a step:\ntry to find all three targets in as few steps as you can.</p>\n<p>Below are full example scenes with their targets marked.</p>\n", "questionnaire": [{"id": "difficulty", "text": "How difficult was the task?", "kind": "likert", "options": ["1 very easy", "2", "3", "4", "5 very hard"], "required": false}, {"id": "strategy", "text": "In a sentence or two: how did you decide where to look?", "kind": "text", "options": null, "required": false}]}','2026-12-15 06:19:59.341950');
CREATE TABLE evaluations (
	id VARCHAR(32) NOT NULL, 
	env VARCHAR(32) NOT NULL, 
	grid_h INTEGER NOT NULL, 
	grid_w INTEGER NOT NULL, 
	agent VARCHAR(128) NOT NULL, 
	episodes INTEGER NOT NULL, 
	runs INTEGER NOT NULL, 
	seed BIGINT NOT NULL, 
	deterministic BOOLEAN NOT NULL, 
	status VARCHAR(16) NOT NULL, 
	done INTEGER NOT NULL, 
	total INTEGER NOT NULL, 
	metrics JSON, 
	error TEXT, 
	attempts INTEGER NOT NULL, 
	created_at DATETIME NOT NULL, 
	started_at DATETIME, 
	finished_at DATETIME, 
	PRIMARY KEY (id)
);
CREATE TABLE policies (
	id VARCHAR(32) NOT NULL, 
	name VARCHAR(128) NOT NULL, 
	kind VARCHAR(16), 
	env VARCHAR(32), 
	grid_h INTEGER, 
	grid_w INTEGER, 
	size INTEGER NOT NULL, 
	sha256 VARCHAR(64) NOT NULL, 
	created_at DATETIME NOT NULL, 
	PRIMARY KEY (id)
);
CREATE TABLE participants (
	id VARCHAR(32) NOT NULL, 
	study_id INTEGER NOT NULL, 
	pid VARCHAR(128) NOT NULL, 
	token VARCHAR(64) NOT NULL, 
	order_seed BIGINT NOT NULL, 
	phase VARCHAR(16) NOT NULL, 
	practice_index INTEGER NOT NULL, 
	trial_index INTEGER NOT NULL, 
	completion_code VARCHAR(64), 
	answers JSON, 
	created_at DATETIME NOT NULL, 
	consent_at DATETIME, 
	instructions_at DATETIME, 
	trials_done_at DATETIME, 
	completed_at DATETIME, 
	PRIMARY KEY (id), 
	UNIQUE (study_id, pid), 
	FOREIGN KEY(study_id) REFERENCES studies (id), 
	UNIQUE (token)
);
INSERT INTO participants VALUES('ZEi5lX2ArA6xH78T',1,'P001','VrzEWq_VYu11bYB43hunGog06Hyblwuc',551468854666265226,'complete',1,2,'VSDEMO','{"difficulty": "2", "strategy": "blue first"}','2026-12-15 06:20:00.359851','2026-12-15 06:20:00.396048','2026-12-15 06:20:00.446045','2026-12-15 06:20:02.882578','2026-12-15 06:20:02.918937');
INSERT INTO participants VALUES('57WLVYX3ORTWcOcy',1,'P002','i92L0uRhOryZ-gq8iK1OV0hssMXcK-86',4377430749322745745,'practice',0,0,NULL,NULL,'2026-12-15 06:20:02.937550','2026-12-15 06:20:02.951437','2026-12-15 06:20:02.966129',NULL,NULL);
INSERT INTO participants VALUES('wef1XethqzUAXbAy',1,'P003','46ofQ6hIIapz-_K1mByzOcWRhZXVR18I',2415878066162173491,'instructions',0,0,NULL,NULL,'2026-12-15 06:20:03.357734','2026-12-15 06:20:03.380157',NULL,NULL,NULL);
CREATE TABLE replays (
	id VARCHAR(32) NOT NULL, 
	env VARCHAR(32) NOT NULL, 
	grid_h INTEGER NOT NULL, 
	grid_w INTEGER NOT NULL, 
	level BIGINT NOT NULL, 
	player VARCHAR(16) NOT NULL, 
	agent VARCHAR(128) NOT NULL, 
	steps INTEGER NOT NULL, 
	success BOOLEAN NOT NULL, 
	spl DOUBLE NOT NULL, 
	data JSON NOT NULL, 
	memory BLOB, 
	has_memory BOOLEAN NOT NULL, 
	episode_id VARCHAR(32), 
	evaluation_id VARCHAR(32), 
	run INTEGER, 
	created_at DATETIME NOT NULL, 
	PRIMARY KEY (id), 
	FOREIGN KEY(evaluation_id) REFERENCES evaluations (id)
);
INSERT INTO replays VALUES('1o6I2FK3A1CvnYkE','gaussian',10,10,11,'human','ZEi5lX2ArA6xH78T',15,1,1.0,'{"env": "gaussian", "grid": [10, 10], "level": 11, "player": "human", "agent": "ZEi5lX2ArA6xH78T", "actions": [0, 0, 4, 1, 1, 1, 1, 1, 1, 1, 1, 4, 0, 3, 4], "positions": [[2, 8], [1, 8], [0, 8], [0, 8], [1, 8], [2, 8], [3, 8], [4, 8], [5, 8], [6, 8], [7, 8], [8, 8], [8, 8], [7, 8], [7, 9], [7, 9]], "found_steps": [3, 12, 15], "target_cells": [[0, 8], [8, 8], [7, 9]], "seed": null, "timestamps": [0.033, 0.0414, 0.0473, 0.0537, 0.0639, 0.083, 0.1103, 0.1568, 0.1755, 0.1954, 0.2162, 0.2291, 0.2422, 0.2581, 0.2763], "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 15, "success": true, "shortest": 15, "spl": 1.0, "found": 3}, "has_memory": false}',NULL,0,'vIJJgzfmAGjnXZSa',NULL,NULL,'2026-12-15 06:20:00.900530');
INSERT INTO replays VALUES('rhLSn8aN11Pq93Bm','gaussian',10,10,12,'human','ZEi5lX2ArA6xH78T',17,1,0.94117647058823528105,'{"env": "gaussian", "grid": [10, 10], "level": 12, "player": "human", "agent": "ZEi5lX2ArA6xH78T", "actions": [0, 0, 0, 0, 3, 3, 3, 4, 2, 2, 2, 2, 2, 4, 1, 2, 4], "positions": [[7, 6], [6, 6], [5, 6], [4, 6], [3, 6], [3, 7], [3, 8], [3, 9], [3, 9], [3, 8], [3, 7], [3, 6], [3, 5], [3, 4], [3, 4], [4, 4], [4, 3], [4, 3]], "found_steps": [8, 14, 17], "target_cells": [[3, 9], [3, 4], [4, 3]], "seed": null, "timestamps": [0.0178, 0.0303, 0.0345, 0.1431, 0.1715, 0.1935, 0.2046, 0.2093, 0.2133, 0.217, 0.3343, 0.3663, 0.371, 0.3754, 0.3791, 0.3824, 0.3858], "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 17, "success": true, "shortest": 16, "spl": 0.9411764705882353, "found": 3}, "has_memory": false}',NULL,0,'rcVcZvnqITOuO_vx',NULL,NULL,'2026-12-15 06:20:01.522918');
INSERT INTO replays VALUES('nwoAROiLD8xjhlYc','gaussian',10,10,1000000001,'human','ZEi5lX2ArA6xH78T',12,1,0.91666666666666662965,'{"env": "gaussian", "grid": [10, 10], "level": 1000000001, "player": "human", "agent": "ZEi5lX2ArA6xH78T", "actions": [2, 2, 2, 2, 2, 2, 2, 2, 4, 4, 0, 4], "positions": [[7, 9], [7, 8], [7, 7], [7, 6], [7, 5], [7, 4], [7, 3], [7, 2], [7, 1], [7, 1], [7, 1], [6, 1], [6, 1]], "found_steps": [9, 9, 12], "target_cells": [[7, 1], [7, 1], [6, 1]], "seed": null, "timestamps": [0.0221, 0.0266, 0.0313, 0.0356, 0.0425, 0.0548, 0.0657, 0.0785, 0.0874, 0.1832, 0.1887, 0.1931], "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 12, "success": true, "shortest": 11, "spl": 0.9166666666666666, "found": 3}, "has_memory": false}',NULL,0,'YYK_hVM0wASEv1f8',NULL,NULL,'2026-12-15 06:20:01.841614');
INSERT INTO replays VALUES('aZWggT5gps7BIMOF','gaussian',10,10,1000000000,'human','ZEi5lX2ArA6xH78T',16,1,0.9375,'{"env": "gaussian", "grid": [10, 10], "level": 1000000000, "player": "human", "agent": "ZEi5lX2ArA6xH78T", "actions": [0, 0, 2, 2, 4, 0, 0, 0, 2, 2, 2, 4, 1, 1, 2, 4], "positions": [[7, 7], [6, 7], [5, 7], [5, 6], [5, 5], [5, 5], [4, 5], [3, 5], [2, 5], [2, 4], [2, 3], [2, 2], [2, 2], [3, 2], [4, 2], [4, 1], [4, 1]], "found_steps": [5, 12, 16], "target_cells": [[5, 5], [2, 2], [4, 1]], "seed": null, "timestamps": [0.0119, 0.0265, 0.0394, 0.0719, 0.0788, 0.0838, 0.096, 0.1003, 0.1041, 0.1732, 0.2219, 0.2532, 0.2781, 0.2832, 0.2873, 0.2911], "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 16, "success": true, "shortest": 15, "spl": 0.9375, "found": 3}, "has_memory": false}',NULL,0,'XE3A5c7wXlXxD2C6',NULL,NULL,'2026-12-15 06:20:02.427339');
INSERT INTO replays VALUES('cQxCgyaqI_sD53hj','gaussian',10,10,1000000002,'human','ZEi5lX2ArA6xH78T',16,1,0.9375,'{"env": "gaussian", "grid": [10, 10], "level": 1000000002, "player": "human", "agent": "ZEi5lX2ArA6xH78T", "actions": [0, 0, 0, 0, 2, 2, 2, 2, 2, 2, 4, 0, 0, 4, 1, 4], "positions": [[9, 8], [8, 8], [7, 8], [6, 8], [5, 8], [5, 7], [5, 6], [5, 5], [5, 4], [5, 3], [5, 2], [5, 2], [4, 2], [3, 2], [3, 2], [4, 2], [4, 2]], "found_steps": [11, 14, 16], "target_cells": [[5, 2], [3, 2], [4, 2]], "seed": null, "timestamps": [0.0243, 0.0358, 0.0412, 0.0459, 0.061, 0.0714, 0.0766, 0.0835, 0.0926, 0.1095, 0.1223, 0.1332, 0.1383, 0.1718, 0.1813, 0.1964], "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 16, "success": true, "shortest": 15, "spl": 0.9375, "found": 3}, "has_memory": false}',NULL,0,'i4aMRdrz7K6Oj2VG',NULL,NULL,'2026-12-15 06:20:02.759451');
INSERT INTO replays VALUES('tdrwNabVxpK6CZei','gaussian',10,10,11,'human','57WLVYX3ORTWcOcy',15,1,1.0,'{"env": "gaussian", "grid": [10, 10], "level": 11, "player": "human", "agent": "57WLVYX3ORTWcOcy", "actions": [0, 0, 4, 1, 1, 1, 1, 1, 1, 1, 1, 4, 0, 3, 4], "positions": [[2, 8], [1, 8], [0, 8], [0, 8], [1, 8], [2, 8], [3, 8], [4, 8], [5, 8], [6, 8], [7, 8], [8, 8], [8, 8], [7, 8], [7, 9], [7, 9]], "found_steps": [3, 12, 15], "target_cells": [[0, 8], [8, 8], [7, 9]], "seed": null, "timestamps": [0.0416, 0.0622, 0.0941, 0.1035, 0.1157, 0.1266, 0.1376, 0.1495, 0.1654, 0.1812, 0.1975, 0.2177, 0.249, 0.3016, 0.3197], "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 15, "success": true, "shortest": 15, "spl": 1.0, "found": 3}, "has_memory": false}',NULL,0,'7Xt6YKKAwAgSmFLG',NULL,NULL,'2026-12-15 06:20:03.338928');
INSERT INTO replays VALUES('wEb1AMB8ZJPwclE5','gaussian',10,10,8,'agent','random',419,1,0.03341288782816229097,'{"env": "gaussian", "grid": [10, 10], "level": 8, "player": "agent", "agent": "random", "actions": [3, 2, 2, 1, 1, 0, 0, 0, 0, 3, 2, 3, 2, 2, 3, 2, 2, 2, 4, 3, 1, 3, 2, 0, 1, 3, 2, 0, 3, 2, 3, 0, 0, 3, 0, 2, 0, 1, 1, 1, 1, 0, 0, 0, 0, 2, 2, 2, 1, 2, 3, 1, 1, 3, 3, 3, 1, 2, 3, 2, 3, 2, 2, 1, 3, 0, 2, 2, 3, 2, 1, 1, 1, 1, 2, 3, 0, 3, 2, 1, 2, 2, 1, 1, 2, 2, 2, 1, 3, 1, 1, 3, 1, 0, 2, 2, 0, 0, 1, 3, 1, 3, 1, 0, 3, 3, 0, 0, 2, 1, 2, 0, 3, 1, 3, 3, 2, 0, 3, 0, 2, 1, 3, 0, 3, 0, 2, 2, 3, 1, 3, 2, 3, 0, 3, 3, 0, 1, 2, 0, 2, 2, 3, 3, 1, 1, 1, 3, 0, 1, 0, 1, 3, 2, 1, 3, 2, 3, 0, 1, 3, 3, 1, 1, 1, 2, 0, 3, 0, 1, 1, 2, 2, 2, 3, 3, 0, 0, 0, 2, 3, 3, 2, 3, 3, 0, 0, 3, 0, 3, 3, 3, 1, 0, 2, 3, 1, 3, 1, 3, 0, 1, 1, 0, 3, 3, 0, 3, 3, 1, 1, 2, 2, 1, 0, 3, 2, 0, 3, 2, 0, 2, 2, 0, 3, 2, 1, 0, 0, 3, 0, 2, 3, 3, 1, 4, 1, 3, 2, 0, 2, 1, 0, 1, 3, 3, 0, 2, 3, 1, 1, 0, 0, 3, 0, 0, 0, 0, 3, 1, 3, 2, 3, 2, 3, 3, 0, 2, 1, 1, 1, 1, 1, 3, 3, 2, 2, 3, 2, 1, 0, 2, 0, 2, 0, 3, 3, 0, 3, 1, 0, 3, 3, 0, 2, 3, 3, 1, 3, 3, 0, 0, 0, 1, 0, 0, 1, 2, 2, 1, 3, 2, 2, 3, 3, 0, 0, 3, 1, 0, 1, 1, 1, 1, 1, 1, 1, 3, 2, 3, 0, 1, 3, 1, 2, 3, 2, 3, 0, 2, 2, 1, 2, 3, 2, 1, 0, 0, 1, 3, 1, 3, 1, 2, 2, 3, 2, 3, 3, 2, 2, 3, 3, 0, 2, 0, 0, 2, 0, 2, 3, 0, 2, 1, 3, 3, 2, 2, 2, 2, 2, 0, 3, 2, 3, 2, 1, 0, 2, 3, 0, 2, 1, 0, 2, 3, 2, 3, 2, 2, 3, 1, 3, 0, 1, 2, 2, 0, 2, 2, 3, 2, 3, 3, 0, 0, 2, 1, 4], "positions": [[5, 7], [5, 8], [5, 7], [5, 6], [6, 6], [7, 6], [6, 6], [5, 6], [4, 6], [3, 6], [3, 7], [3, 6], [3, 7], [3, 6], [3, 5], [3, 6], [3, 5], [3, 4], [3, 3], [3, 3], [3, 4], [4, 4], [4, 5], [4, 4], [3, 4], [4, 4], [4, 5], [4, 4], [3, 4], [3, 5], [3, 4], [3, 5], [2, 5], [1, 5], [1, 6], [0, 6], [0, 5], [0, 5], [1, 5], [2, 5], [3, 5], [4, 5], [3, 5], [2, 5], [1, 5], [0, 5], [0, 4], [0, 3], [0, 2], [1, 2], [1, 1], [1, 2], [2, 2], [3, 2], [3, 3], [3, 4], [3, 5], [4, 5], [4, 4], [4, 5], [4, 4], [4, 5], [4, 4], [4, 3], [5, 3], [5, 4], [4, 4], [4, 3], [4, 2], [4, 3], [4, 2], [5, 2], [6, 2], [7, 2], [8, 2], [8, 1], [8, 2], [7, 2], [7, 3], [7, 2], [8, 2], [8, 1], [8, 0], [9, 0], [9, 0], [9, 0], [9, 0], [9, 0], [9, 0], [9, 1], [9, 1], [9, 1], [9, 2], [9, 2], [8, 2], [8, 1], [8, 0], [7, 0], [6, 0], [7, 0], [7, 1], [8, 1], [8, 2], [9, 2], [8, 2], [8, 3], [8, 4], [7, 4], [6, 4], [6, 3], [7, 3], [7, 2], [6, 2], [6, 3], [7, 3], [7, 4], [7, 5], [7, 4], [6, 4], [6, 5], [5, 5], [5, 4], [6, 4], [6, 5], [5, 5], [5, 6], [4, 6], [4, 5], [4, 4], [4, 5], [5, 5], [5, 6], [5, 5], [5, 6], [4, 6], [4, 7], [4, 8], [3, 8], [4, 8], [4, 7], [3, 7], [3, 6], [3, 5], [3, 6], [3, 7], [4, 7], [5, 7], [6, 7], [6, 8], [5, 8], [6, 8], [5, 8], [6, 8], [6, 9], [6, 8], [7, 8], [7, 9], [7, 8], [7, 9], [6, 9], [7, 9], [7, 9], [7, 9], [8, 9], [9, 9], [9, 9], [9, 8], [8, 8], [8, 9], [7, 9], [8, 9], [9, 9], [9, 8], [9, 7], [9, 6], [9, 7], [9, 8], [8, 8], [7, 8], [6, 8], [6, 7], [6, 8], [6, 9], [6, 8], [6, 9], [6, 9], [5, 9], [4, 9], [4, 9], [3, 9], [3, 9], [3, 9], [3, 9], [4, 9], [3, 9], [3, 8], [3, 9], [4, 9], [4, 9], [5, 9], [5, 9], [4, 9], [5, 9], [6, 9], [5, 9], [5, 9], [5, 9], [4, 9], [4, 9], [4, 9], [5, 9], [6, 9], [6, 8], [6, 7], [7, 7], [6, 7], [6, 8], [6, 7], [5, 7], [5, 8], [5, 7], [4, 7], [4, 6], [4, 5], [3, 5], [3, 6], [3, 5], [4, 5], [3, 5], [2, 5], [2, 6], [1, 6], [1, 5], [1, 6], [1, 7], [2, 7], [2, 7], [3, 7], [3, 8], [3, 7], [2, 7], [2, 6], [3, 6], [2, 6], [3, 6], [3, 7], [3, 8], [2, 8], [2, 7], [2, 8], [3, 8], [4, 8], [3, 8], [2, 8], [2, 9], [1, 9], [0, 9], [0, 9], [0, 9], [0, 9], [1, 9], [1, 9], [1, 8], [1, 9], [1, 8], [1, 9], [1, 9], [0, 9], [0, 8], [1, 8], [2, 8], [3, 8], [4, 8], [5, 8], [5, 9], [5, 9], [5, 8], [5, 7], [5, 8], [5, 7], [6, 7], [5, 7], [5, 6], [4, 6], [4, 5], [3, 5], [3, 6], [3, 7], [2, 7], [2, 8], [3, 8], [2, 8], [2, 9], [2, 9], [1, 9], [1, 8], [1, 9], [1, 9], [2, 9], [2, 9], [2, 9], [1, 9], [0, 9], [0, 9], [1, 9], [0, 9], [0, 9], [1, 9], [1, 8], [1, 7], [2, 7], [2, 8], [2, 7], [2, 6], [2, 7], [2, 8], [1, 8], [0, 8], [0, 9], [1, 9], [0, 9], [1, 9], [2, 9], [3, 9], [4, 9], [5, 9], [6, 9], [7, 9], [7, 9], [7, 8], [7, 9], [6, 9], [7, 9], [7, 9], [8, 9], [8, 8], [8, 9], [8, 8], [8, 9], [7, 9], [7, 8], [7, 7], [8, 7], [8, 6], [8, 7], [8, 6], [9, 6], [8, 6], [7, 6], [8, 6], [8, 7], [9, 7], [9, 8], [9, 8], [9, 7], [9, 6], [9, 7], [9, 6], [9, 7], [9, 8], [9, 7], [9, 6], [9, 7], [9, 8], [8, 8], [8, 7], [7, 7], [6, 7], [6, 6], [5, 6], [5, 5], [5, 6], [4, 6], [4, 5], [5, 5], [5, 6], [5, 7], [5, 6], [5, 5], [5, 4], [5, 3], [5, 2], [4, 2], [4, 3], [4, 2], [4, 3], [4, 2], [5, 2], [4, 2], [4, 1], [4, 2], [3, 2], [3, 1], [4, 1], [3, 1], [3, 0], [3, 1], [3, 0], [3, 1], [3, 0], [3, 0], [3, 1], [4, 1], [4, 2], [3, 2], [4, 2], [4, 1], [4, 0], [3, 0], [3, 0], [3, 0], [3, 1], [3, 0], [3, 1], [3, 2], [2, 2], [1, 2], [1, 1], [2, 1], [2, 1]], "found_steps": [19, 236, 419], "target_cells": [[2, 7], [3, 3], [2, 1]], "seed": 0, "timestamps": null, "version": "0.1.0", "format": "vsearch-replay/1", "metrics": {"steps": 419, "success": true, "shortest": 14, "spl": 0.03341288782816229, "found": 3}, "has_memory": false}',NULL,0,'MTILaRYY5tVP4qUc',NULL,NULL,'2026-12-15 06:20:03.826657');
CREATE TABLE episodes (
	id VARCHAR(32) NOT NULL, 
	env VARCHAR(32) NOT NULL, 
	grid_h INTEGER NOT NULL, 
	grid_w INTEGER NOT NULL, 
	level BIGINT NOT NULL, 
	kind VARCHAR(16) NOT NULL, 
	agent VARCHAR(128), 
	participant_id VARCHAR(32), 
	"index" INTEGER, 
	start_row INTEGER NOT NULL, 
	start_col INTEGER NOT NULL, 
	"row" INTEGER NOT NULL, 
	col INTEGER NOT NULL, 
	step INTEGER NOT NULL, 
	found INTEGER NOT NULL, 
	num_targets INTEGER NOT NULL, 
	target_cells JSON NOT NULL, 
	shortest INTEGER NOT NULL, 
	terminated BOOLEAN NOT NULL, 
	truncated BOOLEAN NOT NULL, 
	replay_id VARCHAR(32), 
	created_at DATETIME NOT NULL, 
	finished_at DATETIME, 
	PRIMARY KEY (id), 
	CONSTRAINT uq_episodes_participant_slot UNIQUE (participant_id, kind, "index"), 
	FOREIGN KEY(participant_id) REFERENCES participants (id)
);
INSERT INTO episodes VALUES('vIJJgzfmAGjnXZSa','gaussian',10,10,11,'practice',NULL,'ZEi5lX2ArA6xH78T',0,2,8,7,9,15,3,3,'[[0, 8], [8, 8], [7, 9]]',15,1,0,'1o6I2FK3A1CvnYkE','2026-12-15 06:20:00.614812','2026-12-15 06:20:00.891139');
INSERT INTO episodes VALUES('rcVcZvnqITOuO_vx','gaussian',10,10,12,'practice',NULL,'ZEi5lX2ArA6xH78T',1,7,6,4,3,17,3,3,'[[3, 9], [3, 4], [4, 3]]',16,1,0,'rhLSn8aN11Pq93Bm','2026-12-15 06:20:01.136155','2026-12-15 06:20:01.522000');
INSERT INTO episodes VALUES('YYK_hVM0wASEv1f8','gaussian',10,10,1000000001,'trial',NULL,'ZEi5lX2ArA6xH78T',0,7,9,6,1,12,3,3,'[[7, 1], [7, 1], [6, 1]]',11,1,0,'nwoAROiLD8xjhlYc','2026-12-15 06:20:01.647475','2026-12-15 06:20:01.840551');
INSERT INTO episodes VALUES('XE3A5c7wXlXxD2C6','gaussian',10,10,1000000000,'trial',NULL,'ZEi5lX2ArA6xH78T',1,7,7,4,1,16,3,3,'[[5, 5], [2, 2], [4, 1]]',15,1,0,'aZWggT5gps7BIMOF','2026-12-15 06:20:02.135111','2026-12-15 06:20:02.426186');
INSERT INTO episodes VALUES('i4aMRdrz7K6Oj2VG','gaussian',10,10,1000000002,'trial',NULL,'ZEi5lX2ArA6xH78T',2,9,8,4,2,16,3,3,'[[5, 2], [3, 2], [4, 2]]',15,1,0,'cQxCgyaqI_sD53hj','2026-12-15 06:20:02.562057','2026-12-15 06:20:02.758426');
INSERT INTO episodes VALUES('7Xt6YKKAwAgSmFLG','gaussian',10,10,11,'practice',NULL,'57WLVYX3ORTWcOcy',0,2,8,7,9,15,3,3,'[[0, 8], [8, 8], [7, 9]]',15,1,0,'tdrwNabVxpK6CZei','2026-12-15 06:20:03.017667','2026-12-15 06:20:03.337402');
INSERT INTO episodes VALUES('JgV-Dq7FX4ZwnBCS','gaussian',10,10,7,'api',NULL,NULL,NULL,9,8,9,7,3,0,3,'[[7, 0], [4, 2], [3, 0]]',20,0,0,NULL,'2026-12-15 06:20:03.562171',NULL);
INSERT INTO episodes VALUES('MTILaRYY5tVP4qUc','gaussian',10,10,8,'agent','random',NULL,NULL,5,7,2,1,419,3,3,'[[2, 7], [3, 3], [2, 1]]',14,1,0,'wEb1AMB8ZJPwclE5','2026-12-15 06:20:03.732141','2026-12-15 06:20:03.732320');
CREATE TABLE events (
	id INTEGER NOT NULL, 
	participant_id VARCHAR(32) NOT NULL, 
	episode_id VARCHAR(32), 
	type VARCHAR(32) NOT NULL, 
	client_ts DOUBLE, 
	server_ts DATETIME NOT NULL, 
	detail JSON, 
	PRIMARY KEY (id), 
	FOREIGN KEY(participant_id) REFERENCES participants (id)
);
INSERT INTO events VALUES(1,'ZEi5lX2ArA6xH78T',NULL,'focus',1.0,'2026-12-15 06:20:02.899976','null');
INSERT INTO events VALUES(2,'ZEi5lX2ArA6xH78T',NULL,'keydown',2.0,'2026-12-15 06:20:02.899976','{"key": "ArrowUp"}');
CREATE TABLE steps (
	id INTEGER NOT NULL, 
	episode_id VARCHAR(32) NOT NULL, 
	seq INTEGER NOT NULL, 
	action INTEGER NOT NULL, 
	"row" INTEGER NOT NULL, 
	col INTEGER NOT NULL, 
	reward DOUBLE NOT NULL, 
	found_now INTEGER NOT NULL, 
	found INTEGER NOT NULL, 
	terminated BOOLEAN NOT NULL, 
	truncated BOOLEAN NOT NULL, 
	server_ts DATETIME NOT NULL, 
	client_ts DOUBLE, 
	PRIMARY KEY (id), 
	CONSTRAINT uq_steps_episode_seq UNIQUE (episode_id, seq), 
	FOREIGN KEY(episode_id) REFERENCES episodes (id)
);
INSERT INTO steps VALUES(1,'vIJJgzfmAGjnXZSa',1,0,1,8,0.0,0,0,0,0,'2026-12-15 06:20:00.647810',100.0);
INSERT INTO steps VALUES(2,'vIJJgzfmAGjnXZSa',2,0,0,8,0.0,0,0,0,0,'2026-12-15 06:20:00.656260',200.0);
INSERT INTO steps VALUES(3,'vIJJgzfmAGjnXZSa',3,4,0,8,0.99000000953674316406,1,1,0,0,'2026-12-15 06:20:00.662139',300.0);
INSERT INTO steps VALUES(4,'vIJJgzfmAGjnXZSa',4,1,1,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:00.668504',400.0);
INSERT INTO steps VALUES(5,'vIJJgzfmAGjnXZSa',5,1,2,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:00.678748',500.0);
INSERT INTO steps VALUES(6,'vIJJgzfmAGjnXZSa',6,1,3,8,0.0,0,1,0,0,'2026-12-15 06:20:00.697811',600.0);
INSERT INTO steps VALUES(7,'vIJJgzfmAGjnXZSa',7,1,4,8,0.0,0,1,0,0,'2026-12-15 06:20:00.725154',700.0);
INSERT INTO steps VALUES(8,'vIJJgzfmAGjnXZSa',8,1,5,8,0.0,0,1,0,0,'2026-12-15 06:20:00.771641',800.0);
INSERT INTO steps VALUES(9,'vIJJgzfmAGjnXZSa',9,1,6,8,0.0,0,1,0,0,'2026-12-15 06:20:00.790352',900.0);
INSERT INTO steps VALUES(10,'vIJJgzfmAGjnXZSa',10,1,7,8,0.0,0,1,0,0,'2026-12-15 06:20:00.810239',1000.0);
INSERT INTO steps VALUES(11,'vIJJgzfmAGjnXZSa',11,1,8,8,0.0,0,1,0,0,'2026-12-15 06:20:00.831062',1100.0);
INSERT INTO steps VALUES(12,'vIJJgzfmAGjnXZSa',12,4,8,8,0.99000000953674316406,1,2,0,0,'2026-12-15 06:20:00.843932',1200.0);
INSERT INTO steps VALUES(13,'vIJJgzfmAGjnXZSa',13,0,7,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:00.857041',1300.0);
INSERT INTO steps VALUES(14,'vIJJgzfmAGjnXZSa',14,3,7,9,0.0,0,2,0,0,'2026-12-15 06:20:00.872879',1400.0);
INSERT INTO steps VALUES(15,'vIJJgzfmAGjnXZSa',15,4,7,9,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:00.891139',1500.0);
INSERT INTO steps VALUES(16,'rcVcZvnqITOuO_vx',1,0,6,6,0.0,0,0,0,0,'2026-12-15 06:20:01.153906',100.0);
INSERT INTO steps VALUES(17,'rcVcZvnqITOuO_vx',2,0,5,6,0.0,0,0,0,0,'2026-12-15 06:20:01.166421',200.0);
INSERT INTO steps VALUES(18,'rcVcZvnqITOuO_vx',3,0,4,6,0.0,0,0,0,0,'2026-12-15 06:20:01.170672',300.0);
INSERT INTO steps VALUES(19,'rcVcZvnqITOuO_vx',4,0,3,6,0.0,0,0,0,0,'2026-12-15 06:20:01.279296',400.0);
INSERT INTO steps VALUES(20,'rcVcZvnqITOuO_vx',5,3,3,7,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:01.307629',500.0);
INSERT INTO steps VALUES(21,'rcVcZvnqITOuO_vx',6,3,3,8,0.0,0,0,0,0,'2026-12-15 06:20:01.329644',600.0);
INSERT INTO steps VALUES(22,'rcVcZvnqITOuO_vx',7,3,3,9,0.0,0,0,0,0,'2026-12-15 06:20:01.340744',700.0);
INSERT INTO steps VALUES(23,'rcVcZvnqITOuO_vx',8,4,3,9,0.99000000953674316406,1,1,0,0,'2026-12-15 06:20:01.345495',800.0);
INSERT INTO steps VALUES(24,'rcVcZvnqITOuO_vx',9,2,3,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:01.349487',900.0);
INSERT INTO steps VALUES(25,'rcVcZvnqITOuO_vx',10,2,3,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:01.353180',1000.0);
INSERT INTO steps VALUES(26,'rcVcZvnqITOuO_vx',11,2,3,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:01.470495',1100.0);
INSERT INTO steps VALUES(27,'rcVcZvnqITOuO_vx',12,2,3,5,0.0,0,1,0,0,'2026-12-15 06:20:01.502485',1200.0);
INSERT INTO steps VALUES(28,'rcVcZvnqITOuO_vx',13,2,3,4,0.0,0,1,0,0,'2026-12-15 06:20:01.507189',1300.0);
INSERT INTO steps VALUES(29,'rcVcZvnqITOuO_vx',14,4,3,4,0.99000000953674316406,1,2,0,0,'2026-12-15 06:20:01.511521',1400.0);
INSERT INTO steps VALUES(30,'rcVcZvnqITOuO_vx',15,1,4,4,0.0,0,2,0,0,'2026-12-15 06:20:01.515242',1500.0);
INSERT INTO steps VALUES(31,'rcVcZvnqITOuO_vx',16,2,4,3,0.0,0,2,0,0,'2026-12-15 06:20:01.518551',1600.0);
INSERT INTO steps VALUES(32,'rcVcZvnqITOuO_vx',17,4,4,3,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:01.522000',1700.0);
INSERT INTO steps VALUES(33,'YYK_hVM0wASEv1f8',1,2,7,8,0.0,0,0,0,0,'2026-12-15 06:20:01.669604',100.0);
INSERT INTO steps VALUES(34,'YYK_hVM0wASEv1f8',2,2,7,7,0.0,0,0,0,0,'2026-12-15 06:20:01.674092',200.0);
INSERT INTO steps VALUES(35,'YYK_hVM0wASEv1f8',3,2,7,6,0.0,0,0,0,0,'2026-12-15 06:20:01.678776',300.0);
INSERT INTO steps VALUES(36,'YYK_hVM0wASEv1f8',4,2,7,5,0.0,0,0,0,0,'2026-12-15 06:20:01.683070',400.0);
INSERT INTO steps VALUES(37,'YYK_hVM0wASEv1f8',5,2,7,4,0.0,0,0,0,0,'2026-12-15 06:20:01.689973',500.0);
INSERT INTO steps VALUES(38,'YYK_hVM0wASEv1f8',6,2,7,3,0.0,0,0,0,0,'2026-12-15 06:20:01.702273',600.0);
INSERT INTO steps VALUES(39,'YYK_hVM0wASEv1f8',7,2,7,2,0.0,0,0,0,0,'2026-12-15 06:20:01.713216',700.0);
INSERT INTO steps VALUES(40,'YYK_hVM0wASEv1f8',8,2,7,1,0.0,0,0,0,0,'2026-12-15 06:20:01.725970',800.0);
INSERT INTO steps VALUES(41,'YYK_hVM0wASEv1f8',9,4,7,1,1.990000009536743164,2,2,0,0,'2026-12-15 06:20:01.734890',900.0);
INSERT INTO steps VALUES(42,'YYK_hVM0wASEv1f8',10,4,7,1,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:01.830694',1000.0);
INSERT INTO steps VALUES(43,'YYK_hVM0wASEv1f8',11,0,6,1,0.0,0,2,0,0,'2026-12-15 06:20:01.836133',1100.0);
INSERT INTO steps VALUES(44,'YYK_hVM0wASEv1f8',12,4,6,1,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:01.840551',1200.0);
INSERT INTO steps VALUES(45,'XE3A5c7wXlXxD2C6',1,0,6,7,0.0,0,0,0,0,'2026-12-15 06:20:02.146965',100.0);
INSERT INTO steps VALUES(46,'XE3A5c7wXlXxD2C6',2,0,5,7,0.0,0,0,0,0,'2026-12-15 06:20:02.161645',200.0);
INSERT INTO steps VALUES(47,'XE3A5c7wXlXxD2C6',3,2,5,6,0.0,0,0,0,0,'2026-12-15 06:20:02.174512',300.0);
INSERT INTO steps VALUES(48,'XE3A5c7wXlXxD2C6',4,2,5,5,0.0,0,0,0,0,'2026-12-15 06:20:02.207051',400.0);
INSERT INTO steps VALUES(49,'XE3A5c7wXlXxD2C6',5,4,5,5,0.99000000953674316406,1,1,0,0,'2026-12-15 06:20:02.213888',500.0);
INSERT INTO steps VALUES(50,'XE3A5c7wXlXxD2C6',6,0,4,5,0.0,0,1,0,0,'2026-12-15 06:20:02.218868',600.0);
INSERT INTO steps VALUES(51,'XE3A5c7wXlXxD2C6',7,0,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:02.231068',700.0);
INSERT INTO steps VALUES(52,'XE3A5c7wXlXxD2C6',8,0,2,5,0.0,0,1,0,0,'2026-12-15 06:20:02.235381',800.0);
INSERT INTO steps VALUES(53,'XE3A5c7wXlXxD2C6',9,2,2,4,0.0,0,1,0,0,'2026-12-15 06:20:02.239243',900.0);
INSERT INTO steps VALUES(54,'XE3A5c7wXlXxD2C6',10,2,2,3,0.0,0,1,0,0,'2026-12-15 06:20:02.308277',1000.0);
INSERT INTO steps VALUES(55,'XE3A5c7wXlXxD2C6',11,2,2,2,0.0,0,1,0,0,'2026-12-15 06:20:02.356984',1100.0);
INSERT INTO steps VALUES(56,'XE3A5c7wXlXxD2C6',12,4,2,2,0.99000000953674316406,1,2,0,0,'2026-12-15 06:20:02.388299',1200.0);
INSERT INTO steps VALUES(57,'XE3A5c7wXlXxD2C6',13,1,3,2,0.0,0,2,0,0,'2026-12-15 06:20:02.413237',1300.0);
INSERT INTO steps VALUES(58,'XE3A5c7wXlXxD2C6',14,1,4,2,0.0,0,2,0,0,'2026-12-15 06:20:02.418328',1400.0);
INSERT INTO steps VALUES(59,'XE3A5c7wXlXxD2C6',15,2,4,1,0.0,0,2,0,0,'2026-12-15 06:20:02.422374',1500.0);
INSERT INTO steps VALUES(60,'XE3A5c7wXlXxD2C6',16,4,4,1,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:02.426186',1600.0);
INSERT INTO steps VALUES(61,'i4aMRdrz7K6Oj2VG',1,0,8,8,0.0,0,0,0,0,'2026-12-15 06:20:02.586363',100.0);
INSERT INTO steps VALUES(62,'i4aMRdrz7K6Oj2VG',2,0,7,8,0.0,0,0,0,0,'2026-12-15 06:20:02.597828',200.0);
INSERT INTO steps VALUES(63,'i4aMRdrz7K6Oj2VG',3,0,6,8,0.0,0,0,0,0,'2026-12-15 06:20:02.603284',300.0);
INSERT INTO steps VALUES(64,'i4aMRdrz7K6Oj2VG',4,0,5,8,0.0,0,0,0,0,'2026-12-15 06:20:02.607975',400.0);
INSERT INTO steps VALUES(65,'i4aMRdrz7K6Oj2VG',5,2,5,7,0.0,0,0,0,0,'2026-12-15 06:20:02.623059',500.0);
INSERT INTO steps VALUES(66,'i4aMRdrz7K6Oj2VG',6,2,5,6,0.0,0,0,0,0,'2026-12-15 06:20:02.633502',600.0);
INSERT INTO steps VALUES(67,'i4aMRdrz7K6Oj2VG',7,2,5,5,0.0,0,0,0,0,'2026-12-15 06:20:02.638704',700.0);
INSERT INTO steps VALUES(68,'i4aMRdrz7K6Oj2VG',8,2,5,4,0.0,0,0,0,0,'2026-12-15 06:20:02.645553',800.0);
INSERT INTO steps VALUES(69,'i4aMRdrz7K6Oj2VG',9,2,5,3,0.0,0,0,0,0,'2026-12-15 06:20:02.654691',900.0);
INSERT INTO steps VALUES(70,'i4aMRdrz7K6Oj2VG',10,2,5,2,0.0,0,0,0,0,'2026-12-15 06:20:02.671539',1000.0);
INSERT INTO steps VALUES(71,'i4aMRdrz7K6Oj2VG',11,4,5,2,0.99000000953674316406,1,1,0,0,'2026-12-15 06:20:02.684393',1100.0);
INSERT INTO steps VALUES(72,'i4aMRdrz7K6Oj2VG',12,0,4,2,0.0,0,1,0,0,'2026-12-15 06:20:02.695271',1200.0);
INSERT INTO steps VALUES(73,'i4aMRdrz7K6Oj2VG',13,0,3,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:02.700325',1300.0);
INSERT INTO steps VALUES(74,'i4aMRdrz7K6Oj2VG',14,4,3,2,0.99000000953674316406,1,2,0,0,'2026-12-15 06:20:02.733849',1400.0);
INSERT INTO steps VALUES(75,'i4aMRdrz7K6Oj2VG',15,1,4,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:02.743316',1500.0);
INSERT INTO steps VALUES(76,'i4aMRdrz7K6Oj2VG',16,4,4,2,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:02.758426',1600.0);
INSERT INTO steps VALUES(77,'7Xt6YKKAwAgSmFLG',1,0,1,8,0.0,0,0,0,0,'2026-12-15 06:20:03.059264',100.0);
INSERT INTO steps VALUES(78,'7Xt6YKKAwAgSmFLG',2,0,0,8,0.0,0,0,0,0,'2026-12-15 06:20:03.079861',200.0);
INSERT INTO steps VALUES(79,'7Xt6YKKAwAgSmFLG',3,4,0,8,0.99000000953674316406,1,1,0,0,'2026-12-15 06:20:03.111776',300.0);
INSERT INTO steps VALUES(80,'7Xt6YKKAwAgSmFLG',4,1,1,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.121200',400.0);
INSERT INTO steps VALUES(81,'7Xt6YKKAwAgSmFLG',5,1,2,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.133403',500.0);
INSERT INTO steps VALUES(82,'7Xt6YKKAwAgSmFLG',6,1,3,8,0.0,0,1,0,0,'2026-12-15 06:20:03.144266',600.0);
INSERT INTO steps VALUES(83,'7Xt6YKKAwAgSmFLG',7,1,4,8,0.0,0,1,0,0,'2026-12-15 06:20:03.155307',700.0);
INSERT INTO steps VALUES(84,'7Xt6YKKAwAgSmFLG',8,1,5,8,0.0,0,1,0,0,'2026-12-15 06:20:03.167141',800.0);
INSERT INTO steps VALUES(85,'7Xt6YKKAwAgSmFLG',9,1,6,8,0.0,0,1,0,0,'2026-12-15 06:20:03.183038',900.0);
INSERT INTO steps VALUES(86,'7Xt6YKKAwAgSmFLG',10,1,7,8,0.0,0,1,0,0,'2026-12-15 06:20:03.198915',1000.0);
INSERT INTO steps VALUES(87,'7Xt6YKKAwAgSmFLG',11,1,8,8,0.0,0,1,0,0,'2026-12-15 06:20:03.215124',1100.0);
INSERT INTO steps VALUES(88,'7Xt6YKKAwAgSmFLG',12,4,8,8,0.99000000953674316406,1,2,0,0,'2026-12-15 06:20:03.235384',1200.0);
INSERT INTO steps VALUES(89,'7Xt6YKKAwAgSmFLG',13,0,7,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.266643',1300.0);
INSERT INTO steps VALUES(90,'7Xt6YKKAwAgSmFLG',14,3,7,9,0.0,0,2,0,0,'2026-12-15 06:20:03.319316',1400.0);
INSERT INTO steps VALUES(91,'7Xt6YKKAwAgSmFLG',15,4,7,9,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:03.337402',1500.0);
INSERT INTO steps VALUES(92,'MTILaRYY5tVP4qUc',1,3,5,8,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(93,'MTILaRYY5tVP4qUc',2,2,5,7,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(94,'MTILaRYY5tVP4qUc',3,2,5,6,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(95,'MTILaRYY5tVP4qUc',4,1,6,6,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(96,'MTILaRYY5tVP4qUc',5,1,7,6,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(97,'MTILaRYY5tVP4qUc',6,0,6,6,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(98,'MTILaRYY5tVP4qUc',7,0,5,6,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(99,'MTILaRYY5tVP4qUc',8,0,4,6,0.0,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(100,'MTILaRYY5tVP4qUc',9,0,3,6,0.0,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(101,'MTILaRYY5tVP4qUc',10,3,3,7,0.0,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(102,'MTILaRYY5tVP4qUc',11,2,3,6,-0.0099999997764825820922,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(103,'MTILaRYY5tVP4qUc',12,3,3,7,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(104,'MTILaRYY5tVP4qUc',13,2,3,6,-0.0099999997764825820922,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(105,'MTILaRYY5tVP4qUc',14,2,3,5,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(106,'MTILaRYY5tVP4qUc',15,3,3,6,-0.0099999997764825820922,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(107,'MTILaRYY5tVP4qUc',16,2,3,5,-0.0099999997764825820922,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(108,'MTILaRYY5tVP4qUc',17,2,3,4,0.0,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(109,'MTILaRYY5tVP4qUc',18,2,3,3,0.0,0,0,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(110,'MTILaRYY5tVP4qUc',19,4,3,3,0.99000000953674316406,1,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(111,'MTILaRYY5tVP4qUc',20,3,3,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(112,'MTILaRYY5tVP4qUc',21,1,4,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(113,'MTILaRYY5tVP4qUc',22,3,4,5,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(114,'MTILaRYY5tVP4qUc',23,2,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(115,'MTILaRYY5tVP4qUc',24,0,3,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(116,'MTILaRYY5tVP4qUc',25,1,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(117,'MTILaRYY5tVP4qUc',26,3,4,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(118,'MTILaRYY5tVP4qUc',27,2,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(119,'MTILaRYY5tVP4qUc',28,0,3,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(120,'MTILaRYY5tVP4qUc',29,3,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(121,'MTILaRYY5tVP4qUc',30,2,3,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(122,'MTILaRYY5tVP4qUc',31,3,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(123,'MTILaRYY5tVP4qUc',32,0,2,5,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(124,'MTILaRYY5tVP4qUc',33,0,1,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(125,'MTILaRYY5tVP4qUc',34,3,1,6,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(126,'MTILaRYY5tVP4qUc',35,0,0,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(127,'MTILaRYY5tVP4qUc',36,2,0,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(128,'MTILaRYY5tVP4qUc',37,0,0,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(129,'MTILaRYY5tVP4qUc',38,1,1,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(130,'MTILaRYY5tVP4qUc',39,1,2,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(131,'MTILaRYY5tVP4qUc',40,1,3,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(132,'MTILaRYY5tVP4qUc',41,1,4,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(133,'MTILaRYY5tVP4qUc',42,0,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(134,'MTILaRYY5tVP4qUc',43,0,2,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(135,'MTILaRYY5tVP4qUc',44,0,1,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(136,'MTILaRYY5tVP4qUc',45,0,0,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(137,'MTILaRYY5tVP4qUc',46,2,0,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(138,'MTILaRYY5tVP4qUc',47,2,0,3,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(139,'MTILaRYY5tVP4qUc',48,2,0,2,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(140,'MTILaRYY5tVP4qUc',49,1,1,2,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(141,'MTILaRYY5tVP4qUc',50,2,1,1,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(142,'MTILaRYY5tVP4qUc',51,3,1,2,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(143,'MTILaRYY5tVP4qUc',52,1,2,2,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(144,'MTILaRYY5tVP4qUc',53,1,3,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(145,'MTILaRYY5tVP4qUc',54,3,3,3,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(146,'MTILaRYY5tVP4qUc',55,3,3,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(147,'MTILaRYY5tVP4qUc',56,3,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(148,'MTILaRYY5tVP4qUc',57,1,4,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(149,'MTILaRYY5tVP4qUc',58,2,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(150,'MTILaRYY5tVP4qUc',59,3,4,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(151,'MTILaRYY5tVP4qUc',60,2,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(152,'MTILaRYY5tVP4qUc',61,3,4,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(153,'MTILaRYY5tVP4qUc',62,2,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(154,'MTILaRYY5tVP4qUc',63,2,4,3,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(155,'MTILaRYY5tVP4qUc',64,1,5,3,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(156,'MTILaRYY5tVP4qUc',65,3,5,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(157,'MTILaRYY5tVP4qUc',66,0,4,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(158,'MTILaRYY5tVP4qUc',67,2,4,3,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(159,'MTILaRYY5tVP4qUc',68,2,4,2,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(160,'MTILaRYY5tVP4qUc',69,3,4,3,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(161,'MTILaRYY5tVP4qUc',70,2,4,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(162,'MTILaRYY5tVP4qUc',71,1,5,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(163,'MTILaRYY5tVP4qUc',72,1,6,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(164,'MTILaRYY5tVP4qUc',73,1,7,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(165,'MTILaRYY5tVP4qUc',74,1,8,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(166,'MTILaRYY5tVP4qUc',75,2,8,1,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(167,'MTILaRYY5tVP4qUc',76,3,8,2,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(168,'MTILaRYY5tVP4qUc',77,0,7,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(169,'MTILaRYY5tVP4qUc',78,3,7,3,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(170,'MTILaRYY5tVP4qUc',79,2,7,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(171,'MTILaRYY5tVP4qUc',80,1,8,2,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(172,'MTILaRYY5tVP4qUc',81,2,8,1,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(173,'MTILaRYY5tVP4qUc',82,2,8,0,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(174,'MTILaRYY5tVP4qUc',83,1,9,0,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(175,'MTILaRYY5tVP4qUc',84,1,9,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(176,'MTILaRYY5tVP4qUc',85,2,9,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(177,'MTILaRYY5tVP4qUc',86,2,9,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(178,'MTILaRYY5tVP4qUc',87,2,9,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(179,'MTILaRYY5tVP4qUc',88,1,9,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(180,'MTILaRYY5tVP4qUc',89,3,9,1,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(181,'MTILaRYY5tVP4qUc',90,1,9,1,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(182,'MTILaRYY5tVP4qUc',91,1,9,1,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(183,'MTILaRYY5tVP4qUc',92,3,9,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(184,'MTILaRYY5tVP4qUc',93,1,9,2,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(185,'MTILaRYY5tVP4qUc',94,0,8,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(186,'MTILaRYY5tVP4qUc',95,2,8,1,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(187,'MTILaRYY5tVP4qUc',96,2,8,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(188,'MTILaRYY5tVP4qUc',97,0,7,0,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(189,'MTILaRYY5tVP4qUc',98,0,6,0,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(190,'MTILaRYY5tVP4qUc',99,1,7,0,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(191,'MTILaRYY5tVP4qUc',100,3,7,1,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(192,'MTILaRYY5tVP4qUc',101,1,8,1,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(193,'MTILaRYY5tVP4qUc',102,3,8,2,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(194,'MTILaRYY5tVP4qUc',103,1,9,2,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(195,'MTILaRYY5tVP4qUc',104,0,8,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(196,'MTILaRYY5tVP4qUc',105,3,8,3,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(197,'MTILaRYY5tVP4qUc',106,3,8,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(198,'MTILaRYY5tVP4qUc',107,0,7,4,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(199,'MTILaRYY5tVP4qUc',108,0,6,4,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(200,'MTILaRYY5tVP4qUc',109,2,6,3,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(201,'MTILaRYY5tVP4qUc',110,1,7,3,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(202,'MTILaRYY5tVP4qUc',111,2,7,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(203,'MTILaRYY5tVP4qUc',112,0,6,2,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(204,'MTILaRYY5tVP4qUc',113,3,6,3,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(205,'MTILaRYY5tVP4qUc',114,1,7,3,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(206,'MTILaRYY5tVP4qUc',115,3,7,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(207,'MTILaRYY5tVP4qUc',116,3,7,5,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(208,'MTILaRYY5tVP4qUc',117,2,7,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(209,'MTILaRYY5tVP4qUc',118,0,6,4,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(210,'MTILaRYY5tVP4qUc',119,3,6,5,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(211,'MTILaRYY5tVP4qUc',120,0,5,5,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(212,'MTILaRYY5tVP4qUc',121,2,5,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(213,'MTILaRYY5tVP4qUc',122,1,6,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(214,'MTILaRYY5tVP4qUc',123,3,6,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(215,'MTILaRYY5tVP4qUc',124,0,5,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(216,'MTILaRYY5tVP4qUc',125,3,5,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(217,'MTILaRYY5tVP4qUc',126,0,4,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(218,'MTILaRYY5tVP4qUc',127,2,4,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(219,'MTILaRYY5tVP4qUc',128,2,4,4,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(220,'MTILaRYY5tVP4qUc',129,3,4,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(221,'MTILaRYY5tVP4qUc',130,1,5,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(222,'MTILaRYY5tVP4qUc',131,3,5,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(223,'MTILaRYY5tVP4qUc',132,2,5,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(224,'MTILaRYY5tVP4qUc',133,3,5,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(225,'MTILaRYY5tVP4qUc',134,0,4,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(226,'MTILaRYY5tVP4qUc',135,3,4,7,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(227,'MTILaRYY5tVP4qUc',136,3,4,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(228,'MTILaRYY5tVP4qUc',137,0,3,8,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(229,'MTILaRYY5tVP4qUc',138,1,4,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(230,'MTILaRYY5tVP4qUc',139,2,4,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(231,'MTILaRYY5tVP4qUc',140,0,3,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(232,'MTILaRYY5tVP4qUc',141,2,3,6,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(233,'MTILaRYY5tVP4qUc',142,2,3,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(234,'MTILaRYY5tVP4qUc',143,3,3,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(235,'MTILaRYY5tVP4qUc',144,3,3,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(236,'MTILaRYY5tVP4qUc',145,1,4,7,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(237,'MTILaRYY5tVP4qUc',146,1,5,7,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(238,'MTILaRYY5tVP4qUc',147,1,6,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(239,'MTILaRYY5tVP4qUc',148,3,6,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(240,'MTILaRYY5tVP4qUc',149,0,5,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(241,'MTILaRYY5tVP4qUc',150,1,6,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(242,'MTILaRYY5tVP4qUc',151,0,5,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(243,'MTILaRYY5tVP4qUc',152,1,6,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(244,'MTILaRYY5tVP4qUc',153,3,6,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(245,'MTILaRYY5tVP4qUc',154,2,6,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(246,'MTILaRYY5tVP4qUc',155,1,7,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(247,'MTILaRYY5tVP4qUc',156,3,7,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(248,'MTILaRYY5tVP4qUc',157,2,7,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(249,'MTILaRYY5tVP4qUc',158,3,7,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(250,'MTILaRYY5tVP4qUc',159,0,6,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(251,'MTILaRYY5tVP4qUc',160,1,7,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(252,'MTILaRYY5tVP4qUc',161,3,7,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(253,'MTILaRYY5tVP4qUc',162,3,7,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(254,'MTILaRYY5tVP4qUc',163,1,8,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(255,'MTILaRYY5tVP4qUc',164,1,9,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(256,'MTILaRYY5tVP4qUc',165,1,9,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(257,'MTILaRYY5tVP4qUc',166,2,9,8,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(258,'MTILaRYY5tVP4qUc',167,0,8,8,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(259,'MTILaRYY5tVP4qUc',168,3,8,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(260,'MTILaRYY5tVP4qUc',169,0,7,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(261,'MTILaRYY5tVP4qUc',170,1,8,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(262,'MTILaRYY5tVP4qUc',171,1,9,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(263,'MTILaRYY5tVP4qUc',172,2,9,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(264,'MTILaRYY5tVP4qUc',173,2,9,7,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(265,'MTILaRYY5tVP4qUc',174,2,9,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(266,'MTILaRYY5tVP4qUc',175,3,9,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(267,'MTILaRYY5tVP4qUc',176,3,9,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(268,'MTILaRYY5tVP4qUc',177,0,8,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(269,'MTILaRYY5tVP4qUc',178,0,7,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(270,'MTILaRYY5tVP4qUc',179,0,6,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(271,'MTILaRYY5tVP4qUc',180,2,6,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(272,'MTILaRYY5tVP4qUc',181,3,6,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(273,'MTILaRYY5tVP4qUc',182,3,6,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(274,'MTILaRYY5tVP4qUc',183,2,6,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(275,'MTILaRYY5tVP4qUc',184,3,6,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(276,'MTILaRYY5tVP4qUc',185,3,6,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(277,'MTILaRYY5tVP4qUc',186,0,5,9,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(278,'MTILaRYY5tVP4qUc',187,0,4,9,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(279,'MTILaRYY5tVP4qUc',188,3,4,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(280,'MTILaRYY5tVP4qUc',189,0,3,9,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(281,'MTILaRYY5tVP4qUc',190,3,3,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(282,'MTILaRYY5tVP4qUc',191,3,3,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(283,'MTILaRYY5tVP4qUc',192,3,3,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(284,'MTILaRYY5tVP4qUc',193,1,4,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(285,'MTILaRYY5tVP4qUc',194,0,3,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(286,'MTILaRYY5tVP4qUc',195,2,3,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(287,'MTILaRYY5tVP4qUc',196,3,3,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(288,'MTILaRYY5tVP4qUc',197,1,4,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(289,'MTILaRYY5tVP4qUc',198,3,4,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(290,'MTILaRYY5tVP4qUc',199,1,5,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(291,'MTILaRYY5tVP4qUc',200,3,5,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(292,'MTILaRYY5tVP4qUc',201,0,4,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(293,'MTILaRYY5tVP4qUc',202,1,5,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(294,'MTILaRYY5tVP4qUc',203,1,6,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(295,'MTILaRYY5tVP4qUc',204,0,5,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(296,'MTILaRYY5tVP4qUc',205,3,5,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(297,'MTILaRYY5tVP4qUc',206,3,5,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(298,'MTILaRYY5tVP4qUc',207,0,4,9,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(299,'MTILaRYY5tVP4qUc',208,3,4,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(300,'MTILaRYY5tVP4qUc',209,3,4,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(301,'MTILaRYY5tVP4qUc',210,1,5,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(302,'MTILaRYY5tVP4qUc',211,1,6,9,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(303,'MTILaRYY5tVP4qUc',212,2,6,8,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(304,'MTILaRYY5tVP4qUc',213,2,6,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(305,'MTILaRYY5tVP4qUc',214,1,7,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(306,'MTILaRYY5tVP4qUc',215,0,6,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(307,'MTILaRYY5tVP4qUc',216,3,6,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(308,'MTILaRYY5tVP4qUc',217,2,6,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(309,'MTILaRYY5tVP4qUc',218,0,5,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(310,'MTILaRYY5tVP4qUc',219,3,5,8,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(311,'MTILaRYY5tVP4qUc',220,2,5,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(312,'MTILaRYY5tVP4qUc',221,0,4,7,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(313,'MTILaRYY5tVP4qUc',222,2,4,6,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(314,'MTILaRYY5tVP4qUc',223,2,4,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(315,'MTILaRYY5tVP4qUc',224,0,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(316,'MTILaRYY5tVP4qUc',225,3,3,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(317,'MTILaRYY5tVP4qUc',226,2,3,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(318,'MTILaRYY5tVP4qUc',227,1,4,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(319,'MTILaRYY5tVP4qUc',228,0,3,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(320,'MTILaRYY5tVP4qUc',229,0,2,5,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(321,'MTILaRYY5tVP4qUc',230,3,2,6,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(322,'MTILaRYY5tVP4qUc',231,0,1,6,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(323,'MTILaRYY5tVP4qUc',232,2,1,5,-0.0099999997764825820922,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(324,'MTILaRYY5tVP4qUc',233,3,1,6,-0.0049999998882412910461,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(325,'MTILaRYY5tVP4qUc',234,3,1,7,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(326,'MTILaRYY5tVP4qUc',235,1,2,7,0.0,0,1,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(327,'MTILaRYY5tVP4qUc',236,4,2,7,0.99000000953674316406,1,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(328,'MTILaRYY5tVP4qUc',237,1,3,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(329,'MTILaRYY5tVP4qUc',238,3,3,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(330,'MTILaRYY5tVP4qUc',239,2,3,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(331,'MTILaRYY5tVP4qUc',240,0,2,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(332,'MTILaRYY5tVP4qUc',241,2,2,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(333,'MTILaRYY5tVP4qUc',242,1,3,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(334,'MTILaRYY5tVP4qUc',243,0,2,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(335,'MTILaRYY5tVP4qUc',244,1,3,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(336,'MTILaRYY5tVP4qUc',245,3,3,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(337,'MTILaRYY5tVP4qUc',246,3,3,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(338,'MTILaRYY5tVP4qUc',247,0,2,8,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(339,'MTILaRYY5tVP4qUc',248,2,2,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(340,'MTILaRYY5tVP4qUc',249,3,2,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(341,'MTILaRYY5tVP4qUc',250,1,3,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(342,'MTILaRYY5tVP4qUc',251,1,4,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(343,'MTILaRYY5tVP4qUc',252,0,3,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(344,'MTILaRYY5tVP4qUc',253,0,2,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(345,'MTILaRYY5tVP4qUc',254,3,2,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(346,'MTILaRYY5tVP4qUc',255,0,1,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(347,'MTILaRYY5tVP4qUc',256,0,0,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(348,'MTILaRYY5tVP4qUc',257,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(349,'MTILaRYY5tVP4qUc',258,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(350,'MTILaRYY5tVP4qUc',259,3,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(351,'MTILaRYY5tVP4qUc',260,1,1,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(352,'MTILaRYY5tVP4qUc',261,3,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(353,'MTILaRYY5tVP4qUc',262,2,1,8,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(354,'MTILaRYY5tVP4qUc',263,3,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(355,'MTILaRYY5tVP4qUc',264,2,1,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(356,'MTILaRYY5tVP4qUc',265,3,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(357,'MTILaRYY5tVP4qUc',266,3,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(358,'MTILaRYY5tVP4qUc',267,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(359,'MTILaRYY5tVP4qUc',268,2,0,8,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(360,'MTILaRYY5tVP4qUc',269,1,1,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(361,'MTILaRYY5tVP4qUc',270,1,2,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(362,'MTILaRYY5tVP4qUc',271,1,3,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(363,'MTILaRYY5tVP4qUc',272,1,4,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(364,'MTILaRYY5tVP4qUc',273,1,5,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(365,'MTILaRYY5tVP4qUc',274,3,5,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(366,'MTILaRYY5tVP4qUc',275,3,5,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(367,'MTILaRYY5tVP4qUc',276,2,5,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(368,'MTILaRYY5tVP4qUc',277,2,5,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(369,'MTILaRYY5tVP4qUc',278,3,5,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(370,'MTILaRYY5tVP4qUc',279,2,5,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(371,'MTILaRYY5tVP4qUc',280,1,6,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(372,'MTILaRYY5tVP4qUc',281,0,5,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(373,'MTILaRYY5tVP4qUc',282,2,5,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(374,'MTILaRYY5tVP4qUc',283,0,4,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(375,'MTILaRYY5tVP4qUc',284,2,4,5,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(376,'MTILaRYY5tVP4qUc',285,0,3,5,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(377,'MTILaRYY5tVP4qUc',286,3,3,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(378,'MTILaRYY5tVP4qUc',287,3,3,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(379,'MTILaRYY5tVP4qUc',288,0,2,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(380,'MTILaRYY5tVP4qUc',289,3,2,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(381,'MTILaRYY5tVP4qUc',290,1,3,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(382,'MTILaRYY5tVP4qUc',291,0,2,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(383,'MTILaRYY5tVP4qUc',292,3,2,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(384,'MTILaRYY5tVP4qUc',293,3,2,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(385,'MTILaRYY5tVP4qUc',294,0,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(386,'MTILaRYY5tVP4qUc',295,2,1,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(387,'MTILaRYY5tVP4qUc',296,3,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(388,'MTILaRYY5tVP4qUc',297,3,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(389,'MTILaRYY5tVP4qUc',298,1,2,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(390,'MTILaRYY5tVP4qUc',299,3,2,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(391,'MTILaRYY5tVP4qUc',300,3,2,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(392,'MTILaRYY5tVP4qUc',301,0,1,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(393,'MTILaRYY5tVP4qUc',302,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(394,'MTILaRYY5tVP4qUc',303,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(395,'MTILaRYY5tVP4qUc',304,1,1,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(396,'MTILaRYY5tVP4qUc',305,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(397,'MTILaRYY5tVP4qUc',306,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(398,'MTILaRYY5tVP4qUc',307,1,1,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(399,'MTILaRYY5tVP4qUc',308,2,1,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(400,'MTILaRYY5tVP4qUc',309,2,1,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(401,'MTILaRYY5tVP4qUc',310,1,2,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(402,'MTILaRYY5tVP4qUc',311,3,2,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(403,'MTILaRYY5tVP4qUc',312,2,2,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(404,'MTILaRYY5tVP4qUc',313,2,2,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(405,'MTILaRYY5tVP4qUc',314,3,2,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(406,'MTILaRYY5tVP4qUc',315,3,2,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(407,'MTILaRYY5tVP4qUc',316,0,1,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(408,'MTILaRYY5tVP4qUc',317,0,0,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(409,'MTILaRYY5tVP4qUc',318,3,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(410,'MTILaRYY5tVP4qUc',319,1,1,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(411,'MTILaRYY5tVP4qUc',320,0,0,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(412,'MTILaRYY5tVP4qUc',321,1,1,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(413,'MTILaRYY5tVP4qUc',322,1,2,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(414,'MTILaRYY5tVP4qUc',323,1,3,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(415,'MTILaRYY5tVP4qUc',324,1,4,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(416,'MTILaRYY5tVP4qUc',325,1,5,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(417,'MTILaRYY5tVP4qUc',326,1,6,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(418,'MTILaRYY5tVP4qUc',327,1,7,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(419,'MTILaRYY5tVP4qUc',328,3,7,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(420,'MTILaRYY5tVP4qUc',329,2,7,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(421,'MTILaRYY5tVP4qUc',330,3,7,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(422,'MTILaRYY5tVP4qUc',331,0,6,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(423,'MTILaRYY5tVP4qUc',332,1,7,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(424,'MTILaRYY5tVP4qUc',333,3,7,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(425,'MTILaRYY5tVP4qUc',334,1,8,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(426,'MTILaRYY5tVP4qUc',335,2,8,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(427,'MTILaRYY5tVP4qUc',336,3,8,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(428,'MTILaRYY5tVP4qUc',337,2,8,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(429,'MTILaRYY5tVP4qUc',338,3,8,9,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(430,'MTILaRYY5tVP4qUc',339,0,7,9,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(431,'MTILaRYY5tVP4qUc',340,2,7,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(432,'MTILaRYY5tVP4qUc',341,2,7,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(433,'MTILaRYY5tVP4qUc',342,1,8,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(434,'MTILaRYY5tVP4qUc',343,2,8,6,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(435,'MTILaRYY5tVP4qUc',344,3,8,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(436,'MTILaRYY5tVP4qUc',345,2,8,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(437,'MTILaRYY5tVP4qUc',346,1,9,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(438,'MTILaRYY5tVP4qUc',347,0,8,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(439,'MTILaRYY5tVP4qUc',348,0,7,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(440,'MTILaRYY5tVP4qUc',349,1,8,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(441,'MTILaRYY5tVP4qUc',350,3,8,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(442,'MTILaRYY5tVP4qUc',351,1,9,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(443,'MTILaRYY5tVP4qUc',352,3,9,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(444,'MTILaRYY5tVP4qUc',353,1,9,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(445,'MTILaRYY5tVP4qUc',354,2,9,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(446,'MTILaRYY5tVP4qUc',355,2,9,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(447,'MTILaRYY5tVP4qUc',356,3,9,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(448,'MTILaRYY5tVP4qUc',357,2,9,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(449,'MTILaRYY5tVP4qUc',358,3,9,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(450,'MTILaRYY5tVP4qUc',359,3,9,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(451,'MTILaRYY5tVP4qUc',360,2,9,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(452,'MTILaRYY5tVP4qUc',361,2,9,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(453,'MTILaRYY5tVP4qUc',362,3,9,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(454,'MTILaRYY5tVP4qUc',363,3,9,8,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(455,'MTILaRYY5tVP4qUc',364,0,8,8,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(456,'MTILaRYY5tVP4qUc',365,2,8,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(457,'MTILaRYY5tVP4qUc',366,0,7,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(458,'MTILaRYY5tVP4qUc',367,0,6,7,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(459,'MTILaRYY5tVP4qUc',368,2,6,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(460,'MTILaRYY5tVP4qUc',369,0,5,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(461,'MTILaRYY5tVP4qUc',370,2,5,5,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(462,'MTILaRYY5tVP4qUc',371,3,5,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(463,'MTILaRYY5tVP4qUc',372,0,4,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(464,'MTILaRYY5tVP4qUc',373,2,4,5,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(465,'MTILaRYY5tVP4qUc',374,1,5,5,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(466,'MTILaRYY5tVP4qUc',375,3,5,6,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(467,'MTILaRYY5tVP4qUc',376,3,5,7,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(468,'MTILaRYY5tVP4qUc',377,2,5,6,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(469,'MTILaRYY5tVP4qUc',378,2,5,5,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(470,'MTILaRYY5tVP4qUc',379,2,5,4,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(471,'MTILaRYY5tVP4qUc',380,2,5,3,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(472,'MTILaRYY5tVP4qUc',381,2,5,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(473,'MTILaRYY5tVP4qUc',382,0,4,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(474,'MTILaRYY5tVP4qUc',383,3,4,3,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(475,'MTILaRYY5tVP4qUc',384,2,4,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(476,'MTILaRYY5tVP4qUc',385,3,4,3,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(477,'MTILaRYY5tVP4qUc',386,2,4,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(478,'MTILaRYY5tVP4qUc',387,1,5,2,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(479,'MTILaRYY5tVP4qUc',388,0,4,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(480,'MTILaRYY5tVP4qUc',389,2,4,1,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(481,'MTILaRYY5tVP4qUc',390,3,4,2,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(482,'MTILaRYY5tVP4qUc',391,0,3,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(483,'MTILaRYY5tVP4qUc',392,2,3,1,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(484,'MTILaRYY5tVP4qUc',393,1,4,1,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(485,'MTILaRYY5tVP4qUc',394,0,3,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(486,'MTILaRYY5tVP4qUc',395,2,3,0,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(487,'MTILaRYY5tVP4qUc',396,3,3,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(488,'MTILaRYY5tVP4qUc',397,2,3,0,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(489,'MTILaRYY5tVP4qUc',398,3,3,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(490,'MTILaRYY5tVP4qUc',399,2,3,0,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(491,'MTILaRYY5tVP4qUc',400,2,3,0,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(492,'MTILaRYY5tVP4qUc',401,3,3,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(493,'MTILaRYY5tVP4qUc',402,1,4,1,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(494,'MTILaRYY5tVP4qUc',403,3,4,2,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(495,'MTILaRYY5tVP4qUc',404,0,3,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(496,'MTILaRYY5tVP4qUc',405,1,4,2,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(497,'MTILaRYY5tVP4qUc',406,2,4,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(498,'MTILaRYY5tVP4qUc',407,2,4,0,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(499,'MTILaRYY5tVP4qUc',408,0,3,0,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(500,'MTILaRYY5tVP4qUc',409,2,3,0,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(501,'MTILaRYY5tVP4qUc',410,2,3,0,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(502,'MTILaRYY5tVP4qUc',411,3,3,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(503,'MTILaRYY5tVP4qUc',412,2,3,0,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(504,'MTILaRYY5tVP4qUc',413,3,3,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(505,'MTILaRYY5tVP4qUc',414,3,3,2,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(506,'MTILaRYY5tVP4qUc',415,0,2,2,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(507,'MTILaRYY5tVP4qUc',416,0,1,2,-0.0099999997764825820922,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(508,'MTILaRYY5tVP4qUc',417,2,1,1,-0.0049999998882412910461,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(509,'MTILaRYY5tVP4qUc',418,1,2,1,0.0,0,2,0,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(510,'MTILaRYY5tVP4qUc',419,4,2,1,0.99000000953674316406,1,3,1,0,'2026-12-15 06:20:03.732320',NULL);
INSERT INTO steps VALUES(511,'JgV-Dq7FX4ZwnBCS',1,0,8,8,0.0,0,0,0,0,'2026-12-15 06:20:03.939158',NULL);
INSERT INTO steps VALUES(512,'JgV-Dq7FX4ZwnBCS',2,2,8,7,0.0,0,0,0,0,'2026-12-15 06:20:03.954591',NULL);
INSERT INTO steps VALUES(513,'JgV-Dq7FX4ZwnBCS',3,1,9,7,-0.0049999998882412910461,0,0,0,0,'2026-12-15 06:20:03.967442',NULL);
CREATE INDEX ix_replays_evaluation_id ON replays (evaluation_id);
CREATE INDEX ix_replays_lookup ON replays (env, level, player);
CREATE INDEX ix_events_participant_id ON events (participant_id);
COMMIT;
